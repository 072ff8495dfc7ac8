"""The parameter table of ``recognizer_node``: its declarations, the README table, the comments
of ``config/recognizer.yaml`` and the recogniser flags of the offline evaluator and the demo all
come from :data:`SPECS` (no rclpy here, so the evaluator imports it without a ROS graph).

The scoring and filter defaults are the core's (:class:`RecognizerConfig`,
:class:`FilterConfig`): the table reads them rather than restating them.
"""

from __future__ import annotations

from gr_drl_ros import paths
from gr_drl_ros.core.bookkeeping import ACTION_SOURCES
from gr_drl_ros.core.filters import CHANNELS, MODES, NOISES, FilterConfig
from gr_drl_ros.core.recognizer import CRITIC_HEADS, MEASURES, RecognizerConfig
from gr_drl_ros.core.scan_denoise import MODES as SCAN_DENOISE_MODES
from gr_drl_ros.nodes.params import ParamSpec, rclpy_specs
from gr_drl_ros.nodes.stack import DEFAULT_WORLD

#: where the robot pose comes from: the odometry topic, or the transform frame_id -> base_frame
POSE_SOURCES = ("odom", "tf")
#: markers are drawn for at most this many goals (the most likely), so their cost is bounded
MAX_MARKER_GOALS = 50
#: the candidate goals when none are given, if the world files cannot be read
_FALLBACK_GOALS = ((3.6, 3.8, 4.0, 1.4, 4.0, -1.4, 3.6, -3.8, 0.4, 4.2), ("G1", "G2", "G3", "G4", "G5"))


def default_goals() -> tuple[tuple[float, ...], tuple[str, ...]]:
    """The default world's goals as the flat ``goals`` parameter and ``goal_ids``."""
    try:
        from sim_bridge.world_config import load_world

        cfg = load_world(DEFAULT_WORLD)
        return tuple(v for g in cfg.goals for v in (float(g.x), float(g.y))), tuple(g.name for g in cfg.goals)
    except Exception:  # the node must start without the sim package's data too
        return _FALLBACK_GOALS


_GOALS, _IDS = default_goals()
_R, _F = RecognizerConfig(), FilterConfig()

SPECS = (
    ParamSpec("model", paths.default_model(), "TD3 checkpoint (path, or a name under the package share dir)",
              read_only=True, doc_default=f"the shipped `{paths.DEFAULT_MODEL}`",
              doc_range="a checkpoint path or a name under the share dir", doc="TD3 checkpoint whose critic scores "
              "the goals"),
    ParamSpec("action_source", "cmd_vel", f"observed action: {' or '.join(ACTION_SOURCES)} (odometry twist, for "
              "robots whose commands are not visible)", read_only=True, choices=ACTION_SOURCES,
              doc="the observed action: the command, or the odometry twist when commands are not visible"),
    ParamSpec("frame_id", "odom", "frame of the goals and outputs when odom carries no frame_id", read_only=True,
              doc="frame of goals and outputs when `odom` carries none"),
    ParamSpec("goals", _GOALS, "candidate goals as a flat list [x1, y1, x2, y2, ...] in the odometry frame "
              "(empty = wait for the candidate_goals topic)", type=list, item=float,
              doc_default=f"the test map's {_IDS[0]}..{_IDS[-1]} `[{', '.join(repr(v) for v in _GOALS)}]`",
              doc_range="x, y pairs, finite, distinct; `[]` = wait for the `candidate_goals` topic",
              doc="candidate goals in the odometry frame"),
    ParamSpec("goal_ids", _IDS, "one id per goal (empty = G1..Gn)", type=list,
              doc_range="one distinct id per goal; `[]` = G1..Gn", doc="goal ids, as published in `goal_estimate.name`"),
    ParamSpec("measure", _R.measure, f"scoring measure: {', '.join(MEASURES)}", choices=MEASURES,
              doc="scoring measure (`maxutil`, the default = the critic's Q at the observed action, the paper's "
              "measure, here with `forgetting`; `boltzmann` = the critic's Boltzmann action model; `likelihood` = "
              "the observed action's log-density under the actor; docs/recognizer.md has the others)"),
    ParamSpec("temperature", _R.temperature, "Boltzmann temperature of the posterior (units of the measure)",
              lo=1e-6, hi=1e6, doc="Boltzmann temperature of the posterior (units of the measure; 26.3 is fitted "
              "once for the default measure with `forgetting` 0.3 and `hold_below` 0.01, jointly with "
              "`advantage_weight` and `distance_weight`, on "
              "tuning drivers in training layouts under clean, sparse and noisy conditions; with the "
              "plain sum the same fit gave 316 for `maxutil`, 5.62 for `boltzmann`, 147 for `likelihood` and 82.5 "
              "for `advantage`, docs/critic_study.md; fit it to another robot with `evaluate calibrate`)"),
    # an empty default (not an unset parameter: an unset one makes rclpy's get_parameters
    # service, and so `ros2 param dump`, answer nothing at all); rclpy types an empty list as a
    # byte array, so the type is dynamic and the node checks what it reads
    ParamSpec("prior", (), "prior weight per goal, positive (empty = uniform)", type=list, item=float, dynamic=True,
              doc_default="`[]` (uniform)", doc_range="positive finite weights, one per goal, or `[]`",
              doc="prior over the goals"),
    ParamSpec("forgetting", _R.forgetting, "fraction of the running score forgotten per update (0 = plain sum)",
              lo=0.0, hi=0.999, doc="fraction of the running score forgotten per update; 0 = the paper's plain sum; "
              "the default 0.3 is fitted once with the default measure, temperature and `hold_below`, under clean, "
              "sparse and noisy conditions (the estimate rests on the last few observations; more forgetting follows "
              "the robot sooner and lets noise through)"),
    ParamSpec("hold_below", _R.hold_below, "an observation whose commanded v (m/s) and omega (rad/s) are both of "
              "magnitude below this leaves the running scores as they are (0 = off)", lo=0.0, hi=10.0,
              doc="an observation whose commanded v (m/s) and omega (rad/s) are both of magnitude below this is "
              "held: the running scores stay as they are (nothing added, nothing forgotten), so a robot standing "
              "still keeps the posterior its motion gave; turning in place is not held; 0 = off; the default is "
              "fitted with `forgetting`, docs/critic_study.md \"Round 6\""),
    ParamSpec("distance_weight", _R.distance_weight, "measure units per metre of straight-line distance to a goal "
              "taken off its running score in the posterior (0 = off)", lo=0.0, hi=1e6,
              doc="measure units per metre of the straight-line distance from the last observed position to each "
              "goal, taken off the goal's running score before the posterior's softmax: nearer goals are a little "
              "more likely; 0 = off; the default 11.4 is fitted once with the default measure, temperature and "
              "`advantage_weight` on the tuning drivers, docs/critic_study.md \"Round 9\" and \"Round 11\""),
    ParamSpec("advantage_weight", _R.advantage_weight, "times the critic's advantage Q1(s, a) - Q1(s, mu(s)) "
              "added to each observation's maxutil score (0 = Q alone; other measures ignore it)",
              lo=0.0, hi=1e6,
              doc="`maxutil` only: that many times the critic's advantage Q1(s, a) - Q1(s, mu(s)) (how much "
              "better the observed command is than the actor's own for the goal) added to each observation's "
              "score, so each goal is scored by Q at what the robot does and by how far that falls short of the "
              "best the critic knows; one actor pass more per update; 0 = the paper's Q alone; the default 0.73 "
              "is fitted once with the temperature and `distance_weight`, docs/critic_study.md \"Round 11\""),
    ParamSpec("own_actor_prior", _R.own_actor_prior, "prior probability that the observed robot drives with "
              "this model's own actor (0 = no own-actor check)", lo=0.0, hi=0.999,
              doc="prior probability that the observed robot drives with this model's own actor: the recogniser "
              "weighs that model (commands within `own_actor_sigma` of the actor's for the goal) against any other "
              "robot (commands anywhere), and publishes the actor's exact answer while the evidence says it is "
              "the actor, the measure's otherwise; for other robots it gives way within a few observations; 0 = "
              "off; docs/recognizer.md \"The own-actor check\""),
    ParamSpec("own_actor_sigma", _R.own_actor_sigma, "width of the own actor's command model, actor units",
              lo=1e-3, hi=1.0, doc="width of the own actor's command model in the own-actor check, actor units "
              "(2.5 % of each command's range by default)"),
    ParamSpec("sigma", _R.sigma, "action likelihood width, actor units (likelihood)", lo=1e-3, hi=10.0,
              doc="width of the action likelihood, actor units (`likelihood` only)"),
    ParamSpec("beta", _R.beta, "rationality of the boltzmann action model, per unit of Q", lo=1e-6, hi=1e6,
              doc="rationality of the `boltzmann` action model, per unit of Q: P(a | s, g) proportional to "
              "exp(beta Q(s, a, g)) over the action grid"),
    ParamSpec("action_grid", _R.action_grid, "points per action dimension of the boltzmann normaliser", lo=2, hi=101,
              doc="points per action dimension of the `boltzmann` normaliser (its square: actions over [-1, 1]^2; "
              "the fit chose 2, the four extreme commands, over 3, 4, 5, 7 and 11); the update costs grow with "
              "its square"),
    ParamSpec("progress_weight", _R.progress_weight, "weight of the value progress in a mixture A+B", lo=0.0, hi=1e6,
              doc="weight of the value-progress part of a mixture measure `A+B`"),
    ParamSpec("critic_head", _R.critic_head, f"Q used: {', '.join(CRITIC_HEADS)}", choices=CRITIC_HEADS,
              doc="which Q: `auto` = min(Q1, Q2) for maxutil, Q1 otherwise"),
    ParamSpec("reorder_tolerance_s", _R.reorder_tolerance_s, "older stamps by up to this are skipped; older by "
              "more reset (a loop)", lo=0.0, hi=3600.0,
              doc="stamps older by up to this are skipped; older by more reset the recogniser (a looping bag)"),
    ParamSpec("scan_denoise", _R.scan_denoise, f"laser median before pooling: {', '.join(SCAN_DENOISE_MODES)} "
              "(auto = only scans whose estimated noise exceeds scan_noise_threshold)", choices=SCAN_DENOISE_MODES,
              doc="median across neighbouring beams before the min-pooling; `auto` = only for scans whose estimated "
              "per-beam noise exceeds `scan_noise_threshold` (clean scans pass unchanged)"),
    ParamSpec("scan_median_window", _R.scan_median_window, "beams in the laser median, odd", lo=3, hi=99,
              range_note="odd", doc="beams in that median"),
    ParamSpec("scan_noise_threshold", _R.scan_noise_threshold, "estimated per-beam laser noise (m) above which "
              "auto denoises", lo=0.0, hi=100.0,
              doc="metres of estimated per-beam laser noise above which `auto` denoises"),
    ParamSpec("score_floor", _R.score_floor, "soft floor -F on each observation's score, so one odd action costs a "
              "goal at most about F (0 = off; likelihood/advantage, maxutil ignores it)", lo=0.0, hi=1e6,
              doc="soft floor -F on each observation's score: one action the actor would not take costs a goal at "
              "most about F (0 = off; `likelihood` and `advantage` only, `maxutil` ignores it; try 5 when the "
              "observed robot is not driven by the shipped policy, docs/results.md \"Another agent\")"),
    ParamSpec("observability", _F.observability, "fraction of observations delivered", lo=0.0, hi=1.0,
              lo_open=True, doc="fraction of observations delivered"),
    ParamSpec("filter_mode", _F.mode, f"how observations go missing: {', '.join(MODES)}", choices=MODES,
              doc="missing observations spread uniformly, or in contiguous outages"),
    ParamSpec("noise", _F.noise, f"observation noise: {', '.join(NOISES)}", choices=NOISES, doc="observation noise"),
    ParamSpec("snr_db", _F.snr_db, "noise SNR in dB, 10 log10(Ps/Pn)", lo=-50.0, hi=200.0),
    ParamSpec("filter_seed", _F.seed, "seed of the filters", lo=0, hi=2**31 - 1),
    ParamSpec("noise_channels", _F.channels, f"channels that get noise: {', '.join(CHANNELS)}", type=list,
              choices=CHANNELS, doc="channels that get noise"),
    ParamSpec("outage_steps", _F.outage_steps, "mean outage length in observations (failure mode)", lo=1.0, hi=1e6,
              doc="mean outage length in observations (`failure`)"),
    ParamSpec("publish_markers", True, f"publish goal_estimate/markers (for the {MAX_MARKER_GOALS} most likely goals) "
              "while something subscribes to it",
              doc=f"publish `goal_estimate/markers` (for the {MAX_MARKER_GOALS} most likely goals); they are built and "
              "sent only while something subscribes (RViz, a recorder)"),
    ParamSpec("max_goals", 1000, "largest candidate goal set accepted (parameter or topic); larger sets are refused "
              "with a warning", lo=1, hi=1_000_000),
    ParamSpec("enable_stamped_cmd_vel", False, "cmd_vel is geometry_msgs/TwistStamped (as Nav2 publishes it with the "
              "parameter of this name), paired with odometry and scan by its stamp", read_only=True,
              doc="subscribe `cmd_vel` as `geometry_msgs/TwistStamped` (paired with odometry and scan by its stamp) "
              "or `Twist`, as Nav2's parameter of that name"),
    ParamSpec("pose_source", "odom", f"where the robot pose comes from: {', '.join(POSE_SOURCES)} (tf: the transform "
              "frame_id -> base_frame on /tf)", read_only=True, choices=POSE_SOURCES,
              doc="where the robot pose comes from: `odom`, or the transform `frame_id -> base_frame` on `/tf` (for a "
              "robot without an odometry topic; needs `action_source: cmd_vel`)"),
    ParamSpec("base_frame", "base_link", "the robot's frame in /tf (pose_source tf)", read_only=True,
              doc="the robot's frame in `/tf` (`pose_source: tf`)"),
    *rclpy_specs(),
)
SPEC = {s.name: s for s in SPECS}
