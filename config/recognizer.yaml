# recognizer_node: live GR_DRL goal recognition (README.md "Parameters" has every parameter: default, range,
# whether it can change live). Defaults live in the code; this file only overrides. `/**` matches
# the node under any name and namespace (robot1/recognizer_node, ...).
# The launch files load this file first, then their arguments (candidate_goals -> goals and
# goal_ids, model, action_source, frame_id) on top. Candidate goals default to the test map's G1..G5.
# The comment after each parameter is written from the code's table:
# python -m gr_drl_ros.nodes.param_docs --write
/**:
  ros__parameters:
    action_source: cmd_vel   # observed action: cmd_vel or odom_twist (odometry twist, for robots whose commands are not visible) (read-only)
    # observation filters: what the observer receives (live). The demo observes everything.
    observability: 1.0       # fraction of observations delivered ((0, 1]; live)
    filter_mode: sampling    # how observations go missing: sampling, failure (live)
    noise: none              # observation noise: none, gaussian, laplace, poisson (live)
    filter_seed: 0           # seed of the filters (0 .. 2^31-1; live)
    publish_markers: true    # publish goal_estimate/markers (for the 50 most likely goals) while something subscribes to it (live)
    # Scoring and posterior are left to the code's defaults (README.md "Parameters"); to pin them, e.g.:
    # measure: maxutil       # scoring measure: maxutil, advantage, likelihood, boltzmann, progress, progress_facing, likelihood+progress, likelihood+progress_facing, boltzmann+progress, boltzmann+progress_facing (live)
    # temperature: 21.5      # Boltzmann temperature of the posterior (units of the measure) (1e-6 .. 1e6; live)
    # forgetting: 0.3        # fraction of the running score forgotten per update (0 = plain sum) (0 .. 0.999; live)
    # hold_below: 0.01       # an observation whose commanded v (m/s) and omega (rad/s) are both of magnitude below this leaves the running scores as they are (0 = off) (0 .. 10; live)
    # own_actor_prior: 0.5   # prior probability that the observed robot drives with this model's own actor (0 = no own-actor check) (0 .. 0.999; live)
    # own_actor_sigma: 0.05  # width of the own actor's command model, actor units (0.001 .. 1; live)
    # snr_db: 50.0           # noise SNR in dB, 10 log10(Ps/Pn) (-50 .. 200; live)
