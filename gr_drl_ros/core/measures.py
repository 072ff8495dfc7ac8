"""The measures: how one observed (state, action) pair scores for every candidate goal, with the
goal-conditioned TD3 critic and actor (Fang et al. 2023, section 3, and the measures that fix
the bias of its raw Q). No rclpy, no message types; :mod:`gr_drl_ros.core.recognizer` turns
these scores into running scores and posteriors.

For each candidate goal g the goal-relative state s_i^g is rebuilt with
:func:`gr_drl_ros.core.state.build_states` (all goals at once) and one *measure* scores the pair:

- ``maxutil`` (the paper): Q(s_i^g, a_i); the paper's answer is argmax_g sum_i Q(s_i^g, a_i).
  With ``advantage_weight`` k > 0 (``RecognizerConfig.advantage_weight``), k times the
  ``advantage`` below (on Q1, not floored) is added to each score: Q(s_i^g, a_i) + k
  (Q1(s_i^g, a_i) - Q1(s_i^g, mu(s_i^g))), one actor pass more (docs/critic_study.md "Round 11").
- ``advantage``: Q(s_i^g, a_i) - Q(s_i^g, mu(s_i^g)) (<= 0 for a critic the actor maximises):
  removes the "how good is this state for g" part that biases raw Q towards near goals.
- ``likelihood``: -||a_i - mu(s_i^g)||^2 / (2 sigma^2), the log-density of the observed
  action under a Gaussian around the actor's action for g (the continuous analogue of
  GRAQL's KL / DRACO's distance); with ``temperature`` 1 the posterior is Bayes' rule.
- ``boltzmann``: log P(a_i | s_i^g) of a Boltzmann-rational actor on the critic,
  beta Q(s_i^g, a_i) - log sum_{a' in A} exp(beta Q(s_i^g, a')), with A the
  ``action_grid`` x ``action_grid`` grid over the actor's [-1, 1]^2 (the log-probability of
  a_i when it is a grid point; for other actions the grid's log-probability at that Q). Q is
  used at the action the robot took *and* against every action it could have taken, so a
  state that is good for g whatever the robot does adds nothing.
- ``progress``: value progress, V(s_i^g) - V(s_j^g) with the learned cost-to-go
  V(s, g) = Q(s, mu(s), g) and j the previous *delivered* observation (0 at the first):
  how much the robot advanced towards g since it was last seen, the learned analogue of
  Masters and Sardina's cost difference. The running sum telescopes to
  V(s_now^g) - V(s_first^g), so it does not depend on how often the robot is seen.
- ``progress_facing``: the same with V evaluated as if the robot faced g (the state's goal
  bearing set to 0, everything else as observed): a critic that values facing a goal
  credits a robot turning in place towards it with progress it has not made; this
  variant removes the bearing from V and keeps the distance and the laser.
- mixtures ``A+B`` of one action measure A (``likelihood`` or ``boltzmann``) and one
  progress measure B: score_A + ``progress_weight`` * score_B.

Which Q (``critic_head``): ``auto`` (default) uses the clipped double-Q value min(Q1, Q2)
(:meth:`gr_drl_ros.core.td3.Critic.q_min`, the value TD3 trusts for its targets) for ``maxutil``
and the first head Q1 for every other measure: TD3's actor is trained to maximise Q1, so only
with Q1 is Q(s, mu(s)) the maximum the advantage is measured against (and V the actor's value). ``q1`` or ``min`` force one head
for both (docs/recognizer.md compares them). Every observation costs one batched critic pass
over all goals (``maxutil``), one actor pass (``likelihood``), one actor and one critic pass
over 2G rows (``advantage``), one actor and one critic pass over G rows (progress), or the
critic's state layer over G rows and its combined layer over ``action_grid``^2 x G rows
(``boltzmann``).

Progress measures keep state between observations (the previous delivered observation's
V); the offline path therefore returns, for them, the action part and V itself per step
((T, 2, G), see :func:`score_batch`), and
:func:`gr_drl_ros.core.recognizer.posteriors_from_scores` takes the
differences over the delivered steps.

Robust scores (``score_floor`` F > 0, off by default): each observation's score is softly
floored, ``score_g <- log(exp(score_g) + exp(-F))``, so one action the actor would not take
costs a goal at most about F. For ``likelihood`` this is the log-density of a mixture of the
Gaussian with a small uniform outlier part, so a robot that is not the recogniser's own policy
cannot make it overconfident through a few odd steps. It applies to the scores <= 0 of
``likelihood``, ``advantage`` and ``boltzmann`` (in a mixture, to its action part); ``maxutil``
(raw Q, and its advantage term) and progress ignore it.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import weakref
from typing import Optional

import numpy as np
import torch

from gr_drl_ros.core.rows import Rows
from gr_drl_ros.core.scan_denoise import ScanDenoise
from gr_drl_ros.core.state import StateSpec, build_states, cmd_to_action, laser_sectors
from gr_drl_ros.core.td3 import Policy

#: measures of one observation alone
ACTION_MEASURES = ("maxutil", "advantage", "likelihood", "boltzmann")
#: value-progress measures (differences of V between delivered observations)
PROGRESS_MEASURES = ("progress", "progress_facing")
#: action measures a progress measure can be mixed with (``A+B``)
MIXABLE = ("likelihood", "boltzmann")
MEASURES = ACTION_MEASURES + PROGRESS_MEASURES + tuple(f"{a}+{b}" for a in MIXABLE for b in PROGRESS_MEASURES)
#: the measures whose scores are <= 0 and take ``score_floor`` (raw Q does not)
FLOORED_MEASURES = ("advantage", "likelihood", "boltzmann")
CRITIC_HEADS = ("auto", "q1", "min")
#: the ``boltzmann`` action model's defaults (``RecognizerConfig.beta`` and ``action_grid`` take
#: them, so the online and offline paths agree): fitted once with the default temperature, see
#: :class:`gr_drl_ros.core.recognizer.RecognizerConfig`
DEFAULT_BETA = 0.1
DEFAULT_ACTION_GRID = 2
#: rows per forward pass in the offline path: small enough that a layer's activations stay in
#: the CPU cache (4096 x 256 float32 = 4 MiB; on the 2-core development machine the actor runs
#: 2x faster than with 65536-row passes); the result does not depend on it
_CHUNK_ROWS = 2048
#: (row, grid action) pairs per chunk of the ``boltzmann`` measure's combined layer: a chunk's
#: activations (2048 x 256 float32 = 2 MiB) stay in the cache; on the 2-core development machine
#: 2x faster than 65536 pairs; the result does not depend on it
_CHUNK_PAIRS = 2048


#: the number formats the offline path can run the networks' hidden layers in
#: (:func:`score_batch`'s ``precision``)
PRECISIONS = ("float32", "bfloat16")
_precision: contextvars.ContextVar[str] = contextvars.ContextVar("gr_drl_ros_precision", default="float32")
#: bfloat16 copies of layers' weights, kept while a layer lives and its weights are unchanged
_low: "weakref.WeakKeyDictionary[torch.nn.Linear, tuple]" = weakref.WeakKeyDictionary()


def check_precision(precision: str) -> str:
    """``precision`` if it is one of :data:`PRECISIONS`; ValueError naming it otherwise."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision '{precision}' is not one of {', '.join(PRECISIONS)}")
    return precision


@contextlib.contextmanager
def _in_precision(precision: str):
    """Run the networks' hidden layers in ``precision`` within the block (this thread only)."""
    token = _precision.set(check_precision(precision))
    try:
        yield
    finally:
        _precision.reset(token)


def _bf16(layer: torch.nn.Linear, cols: Optional[int] = None) -> tuple[torch.Tensor, torch.Tensor]:
    """A layer's bias and transposed weight (its first ``cols`` input columns) in bfloat16,
    converted once per version of the weights."""
    key = (cols, layer.weight._version, layer.bias._version)
    hit = _low.get(layer)
    if hit is None or hit[0] != key:
        w = layer.weight if cols is None else layer.weight[:, :cols]
        hit = (key, layer.bias.detach().bfloat16(), w.detach().T.contiguous().bfloat16())
        _low[layer] = hit
    return hit[1], hit[2]


def _low_precision() -> bool:
    return _precision.get() == "bfloat16"


def _actor(policy: Policy, s: torch.Tensor) -> torch.Tensor:
    """mu(s); under ``bfloat16`` (:func:`_in_precision`) the two hidden layers run in bfloat16
    and the output layer in float32."""
    a = policy.actor
    if not _low_precision():
        return a(s)
    b1, w1 = _bf16(a.l1)
    b2, w2 = _bf16(a.l2)
    h = torch.addmm(b2, torch.addmm(b1, s.bfloat16(), w1).relu_(), w2).relu_()
    return torch.tanh(a.l3(h.float()))


def measure_parts(measure: str) -> tuple[Optional[str], Optional[str]]:
    """(action measure or None, progress measure or None) of a measure name.

    Raises:
        ValueError: not one of :data:`MEASURES`.
    """
    if measure not in MEASURES:
        raise ValueError(f"measure '{measure}' is not one of {', '.join(MEASURES)}")
    if "+" in measure:
        a, b = measure.split("+")
        return a, b
    return (None, measure) if measure in PROGRESS_MEASURES else (measure, None)


def resolve_head(measure: str, head: str) -> str:
    """The critic head ``auto`` stands for: ``min`` for maxutil, ``q1`` otherwise."""
    if head != "auto":
        return head
    return "min" if measure == "maxutil" else "q1"


def _q(policy: Policy, s: torch.Tensor, a: torch.Tensor, head: str) -> torch.Tensor:
    """Q1, or min(Q1, Q2) (:meth:`gr_drl_ros.core.td3.Critic.q_min`) for ``min``: (N,). Each head
    as :func:`_state_part` plus the action's part, with no concatenated input (the offline
    default's hot path, issue 14's throughput target)."""
    c = policy.critic
    # each state part is used once here, so the action's part is added to it in place
    q1 = _head_at(_q1_pre(policy, s), c.c1, c.q1, a, in_place=True)
    if head != "min":
        return q1
    return torch.minimum(q1, _head_at(_state_part(c.s2, c.c2, s), c.c2, c.q2, a, in_place=True))


def _state_part(s_l: torch.nn.Linear, c_l: torch.nn.Linear, s: torch.Tensor) -> torch.Tensor:
    """The state part of a critic head's combined layer, L_s W_s + b: (N, H2). The action enters
    that layer linearly (L_c = ReLU(L_s W_s + a W_a + b), :class:`gr_drl_ros.core.td3.Critic`),
    so one state pass serves any number of actions. Under ``bfloat16`` (:func:`_in_precision`)
    both matrix products run in bfloat16 (float32 accumulation) and the result is float32."""
    if _low_precision():
        b1, w1 = _bf16(s_l)
        bc, wc = _bf16(c_l, s_l.out_features)
        return torch.addmm(bc, torch.addmm(b1, s.bfloat16(), w1).relu_(), wc).float()
    h = s_l(s).relu_()
    return torch.addmm(c_l.bias, h, c_l.weight[:, :h.shape[-1]].T)


def _action_weights(c_l: torch.nn.Linear, action_dim: int) -> torch.Tensor:
    """W_a of a combined layer (its last ``action_dim`` input columns): (H2, action_dim)."""
    return c_l.weight[:, c_l.in_features - action_dim:]


def _q1_pre(policy: Policy, s: torch.Tensor) -> torch.Tensor:
    """Q1's :func:`_state_part`; Q2 is never computed where only Q1 is used."""
    return _state_part(policy.critic.s1, policy.critic.c1, s)


def _head_at(pre: torch.Tensor, c_l: torch.nn.Linear, q_l: torch.nn.Linear, a: torch.Tensor,
             in_place: bool = False) -> torch.Tensor:
    """One critic head's Q of rows whose state part is ``pre`` (:func:`_state_part`) at actions
    ``a`` (N, 2): (N,). ``in_place`` overwrites ``pre`` (1.2-1.3x faster on 4096 rows: no
    second N x H2 buffer), for a caller that does not use it again."""
    w_a = _action_weights(c_l, a.shape[-1]).T
    combined = pre.addmm_(a, w_a) if in_place else torch.addmm(pre, a, w_a)
    return combined.relu_() @ q_l.weight[0] + q_l.bias[0]


def _q1_at(policy: Policy, pre: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    """Q1 of rows whose state part is ``pre`` (:func:`_q1_pre`) at actions ``a`` (N, 2): (N,)."""
    return _head_at(pre, policy.critic.c1, policy.critic.q1, a)


@functools.lru_cache(maxsize=8)
def _grid_tensor(n: int) -> torch.Tensor:
    return torch.from_numpy(action_grid(n))


def action_grid(n: int) -> np.ndarray:
    """The (n * n, 2) grid of actions over [-1, 1]^2 that ``boltzmann`` normalises over."""
    if n < 2:
        raise ValueError(f"action_grid={n!r} must be an integer >= 2")
    u = np.linspace(-1.0, 1.0, int(n), dtype=np.float32)
    return np.stack(np.meshgrid(u, u, indexing="ij"), -1).reshape(-1, 2)


def _q_many(policy: Policy, s: torch.Tensor, acts: torch.Tensor, head: str) -> torch.Tensor:
    """Q(s_n, acts_k) for every row n and action k: (N, K). The critic's state layer runs once
    per row (:func:`_state_part`), so only the combined and output layers run N x K times."""
    c = policy.critic
    heads = [(c.s1, c.c1, c.q1)] + ([(c.s2, c.c2, c.q2)] if head == "min" else [])
    out = [_q_pre_many(_state_part(s_l, c_l, s), acts @ _action_weights(c_l, acts.shape[-1]).T, q_l)
           for s_l, c_l, q_l in heads]
    return out[0] if len(out) == 1 else torch.minimum(out[0], out[1])


def _q_pre_many(pre_s: torch.Tensor, pre_a: torch.Tensor, q_l: torch.nn.Linear) -> torch.Tensor:
    """(N, H2) state parts and (K, H2) action parts of a combined layer -> Q (N, K)."""
    return (pre_s[:, None, :] + pre_a[None, :, :]).relu_() @ q_l.weight[0] + q_l.bias[0]


def _boltzmann(policy: Policy, s: torch.Tensor, a: torch.Tensor, head: str, beta: float,
               grid: torch.Tensor) -> torch.Tensor:
    """beta Q(s, a) - logsumexp_k beta Q(s, grid_k) per row, in chunks of rows."""
    if head == "q1":
        return _boltzmann_q1(policy, _q1_pre(policy, s), a, beta, grid)
    rows = max(1, _CHUNK_PAIRS // (grid.shape[0] + 1))
    out = []
    for lo in range(0, s.shape[0], rows):
        ss, aa = s[lo:lo + rows], a[lo:lo + rows]
        q_grid = beta * _q_many(policy, ss, grid, head)
        q_obs = beta * _q(policy, ss, aa, head)
        out.append(q_obs - torch.logsumexp(q_grid.double(), -1).to(q_obs.dtype))
    return torch.cat(out)


def _boltzmann_q1(policy: Policy, pre: torch.Tensor, a: torch.Tensor, beta: float,
                  grid: torch.Tensor) -> torch.Tensor:
    """:func:`_boltzmann` on Q1 from the rows' state parts (:func:`_q1_pre`)."""
    c = policy.critic
    pre_grid = grid @ _action_weights(c.c1, grid.shape[-1]).T  # (K, H2), once per call
    q_obs = beta * _q1_at(policy, pre, a)
    rows = max(1, _CHUNK_PAIRS // grid.shape[0])
    lse = torch.cat([torch.logsumexp(beta * _q_pre_many(pre[lo:lo + rows], pre_grid, c.q1).double(), -1)
                     for lo in range(0, pre.shape[0], rows)])
    return q_obs - lse.to(q_obs.dtype)


def _face_goal(s: torch.Tensor, spec: StateSpec) -> torch.Tensor:
    """States with the goal bearing set to 0 (cos 1, sin 0), the layout of
    :func:`gr_drl_ros.core.state.build_states`: sectors, distance, cos, sin, prev v, prev omega."""
    s = s.clone()
    s[:, spec.sectors + 1] = 1.0
    s[:, spec.sectors + 2] = 0.0
    return s


def _value(policy: Policy, s: torch.Tensor, kind: str, head: str) -> torch.Tensor:
    """V(s) = Q(s, mu(s)) (``progress``) or the same facing the goal (``progress_facing``)."""
    if kind == "progress_facing":
        s = _face_goal(s, policy.spec)
    return _q(policy, s, _actor(policy, s), head)


def _boltzmann_progress_q1(policy: Policy, s: torch.Tensor, a: torch.Tensor, prog_m: str, beta: float,
                           grid: torch.Tensor) -> torch.Tensor:
    """A ``boltzmann+progress*`` mixture on Q1 in one state pass: the observed states and the
    states V is taken at (the same, or facing the goal) go through Q1's state layer together.
    Returns (2, N): the Boltzmann log-probability and V."""
    n = s.shape[0]
    s_v = _face_goal(s, policy.spec) if prog_m == "progress_facing" else s
    pre = _q1_pre(policy, torch.cat([s, s_v]) if prog_m == "progress_facing" else s)
    pre_v = pre[n:] if prog_m == "progress_facing" else pre
    return torch.stack([_boltzmann_q1(policy, pre[:n], a, beta, grid), _q1_at(policy, pre_v, _actor(policy, s_v))])


def _maxutil_advantage(policy: Policy, s: torch.Tensor, a: torch.Tensor, head: str, weight: float) -> torch.Tensor:
    """``maxutil`` with ``weight`` times Q1's advantage added: Q(s, a) + weight (Q1(s, a) -
    Q1(s, mu(s))), Q the critic ``head``; Q1's state part serves both of its actions."""
    c = policy.critic
    pre1 = _q1_pre(policy, s)
    q1_mu = _head_at(pre1, c.c1, c.q1, _actor(policy, s))
    q1 = _head_at(pre1, c.c1, c.q1, a, in_place=True)
    q = q1 if head != "min" else torch.minimum(q1, _head_at(_state_part(c.s2, c.c2, s), c.c2, c.q2, a, in_place=True))
    return q + weight * (q1 - q1_mu)


def _action_scores(policy: Policy, s: torch.Tensor, a: torch.Tensor, measure: str, sigma: float,
                   head: str, beta: float, grid: Optional[torch.Tensor], advantage_weight: float = 0.0) -> torch.Tensor:
    if measure == "maxutil":
        return _q(policy, s, a, head) if advantage_weight == 0.0 else \
            _maxutil_advantage(policy, s, a, head, advantage_weight)
    if measure == "likelihood":
        mu = _actor(policy, s)
        return -((a - mu) ** 2).sum(-1) / (2.0 * sigma * sigma)
    if measure == "boltzmann":
        return _boltzmann(policy, s, a, head, beta, grid)
    # advantage: one critic pass over [s, a] and [s, mu(s)] stacked
    mu = _actor(policy, s)
    q = _q(policy, torch.cat([s, s]), torch.cat([a, mu]), head)
    n = s.shape[0]
    return q[:n] - q[n:]


def score_states(policy: Policy, states: np.ndarray, actions: np.ndarray, measure: str,
                 sigma: float = 0.3, critic_head: str = "auto", beta: float = DEFAULT_BETA,
                 grid_size: int = DEFAULT_ACTION_GRID, precision: str = "float32",
                 advantage_weight: float = 0.0) -> np.ndarray:
    """Per-row scores of goal-relative states against the observed actions.

    Args:
        policy: the loaded model.
        states: (..., G, dim) float32 states (from :func:`build_states`).
        actions: (..., 2) observed actions in actor units, broadcast over goals.
        measure: one of :data:`MEASURES`.
        sigma: likelihood width (actor units).
        critic_head: ``auto``, ``q1`` or ``min`` (see :func:`resolve_head`).
        beta, grid_size: the ``boltzmann`` action model (``RecognizerConfig.beta`` and
            ``action_grid``).
        precision: ``float32`` (the node's), or ``bfloat16`` for the networks' hidden layers
            (float32 accumulation, input and output layers in float32): about 3x faster on a
            CPU with AMX or AVX512-BF16, scores within a small fraction of a temperature of
            float32's (docs/bags.md "Faster, in bfloat16"); slower on a CPU without them.
        advantage_weight: >= 0, ``maxutil`` only: that many times Q1's advantage Q1(s, a) -
            Q1(s, mu(s)) added to each score (``RecognizerConfig.advantage_weight``).
    Returns:
        (..., G) float64 scores of an action measure; for a measure with a progress part
        (..., 2, G): the action part (zeros for a pure progress measure) and V(s) (the
        progress is taken between observations, by the caller).
    """
    act_m, prog_m = measure_parts(measure)
    if critic_head not in CRITIC_HEADS:
        raise ValueError(f"critic_head '{critic_head}' is not one of {', '.join(CRITIC_HEADS)}")
    states = np.asarray(states, dtype=np.float32)
    lead = states.shape[:-1]
    flat_s = states.reshape(-1, states.shape[-1])
    # a copy: a broadcast view is read-only, and torch warns about tensors of read-only arrays
    acts = np.array(np.broadcast_to(np.asarray(actions, dtype=np.float32)[..., None, :], (*lead, 2)).reshape(-1, 2))
    grid = _grid_tensor(int(grid_size)) if act_m == "boltzmann" else None
    out = np.zeros((2, flat_s.shape[0]), dtype=np.float64)
    with torch.inference_mode(), _in_precision(precision):
        for lo in range(0, flat_s.shape[0], _CHUNK_ROWS):
            s = torch.from_numpy(np.ascontiguousarray(flat_s[lo:lo + _CHUNK_ROWS]))
            hi = lo + s.shape[0]
            a = torch.from_numpy(np.ascontiguousarray(acts[lo:hi])) if act_m is not None else None
            if act_m == "boltzmann" and prog_m is not None and \
                    resolve_head(act_m, critic_head) == resolve_head(prog_m, critic_head) == "q1":
                out[:, lo:hi] = _boltzmann_progress_q1(policy, s, a, prog_m, beta, grid).double().numpy()
                continue
            if act_m is not None:
                out[0, lo:hi] = _action_scores(policy, s, a, act_m, sigma, resolve_head(act_m, critic_head),
                                               beta, grid, advantage_weight).double().numpy()
            if prog_m is not None:
                out[1, lo:hi] = _value(policy, s, prog_m, resolve_head(prog_m, critic_head)).double().numpy()
    if prog_m is None:
        return out[0].reshape(lead)
    return np.moveaxis(out.reshape(2, *lead), 0, -2)


def score_batch(policy: Policy, scans: np.ndarray, poses: np.ndarray, prev_cmds: np.ndarray,
                cmds: np.ndarray, goals: np.ndarray, measure: str = "likelihood", sigma: float = 0.3,
                critic_head: str = "auto", denoise: ScanDenoise = ScanDenoise(),
                beta: float = DEFAULT_BETA, grid_size: int = DEFAULT_ACTION_GRID,
                precision: str = "float32", advantage_weight: float = 0.0) -> np.ndarray:
    """Offline path: per-step scores of a whole trajectory for every goal, batched over time.

    Args:
        policy: the loaded model.
        scans: (T, beams) ranges (an array, or :class:`gr_drl_ros.core.rows.Rows` of one:
            gathered block by block), or (T, sectors) laser sectors already pooled (from
            :func:`laser_sectors`; these are not denoised).
        poses: (T, 3) x, y, yaw.
        prev_cmds: (T, 2) command in force before each step (SI).
        cmds: (T, 2) observed command at each step (SI).
        goals: (G, 2).
        measure, sigma, critic_head, beta: as in :class:`~gr_drl_ros.core.recognizer.RecognizerConfig`; ``grid_size`` is
            its ``action_grid``.
        denoise: the scan denoiser (``RecognizerConfig.denoise``; default ``auto``).
        precision, advantage_weight: as in :func:`score_states`.
    Returns:
        (T, G) per-step scores for an action measure, equal to what :class:`~gr_drl_ros.core.recognizer.Recognizer`
        computes per observation; (T, 2, G) for a measure with a progress part (the action
        part, and V per step), which ``recognizer.posteriors_from_scores`` (or
        ``recognizer.delivered_step_scores``) turns into the per-observation scores.
    """
    spec = policy.spec
    check_precision(precision)
    scans = scans if isinstance(scans, Rows) else np.asarray(scans)  # Rows: gathered block by block
    if scans.ndim != 2:
        raise ValueError(f"scans have shape {scans.shape}, expected (T, {spec.sectors}) or (T, {spec.beams})")
    pooled = scans.shape[1] == spec.sectors and spec.sectors != spec.beams
    goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    poses, prev_cmds = np.asarray(poses, dtype=np.float64), np.asarray(prev_cmds, dtype=np.float64)
    actions = cmd_to_action(np.asarray(cmds, dtype=np.float64), spec)
    T = scans.shape[0]
    progress = measure_parts(measure)[1] is not None
    out = np.empty((T, 2, goals.shape[0]) if progress else (T, goals.shape[0]))
    # in blocks of time steps, so that scans, states and activations of a block stay in the cache
    step = max(1, _CHUNK_ROWS // max(1, goals.shape[0]))
    for lo in range(0, T, step):
        hi = min(T, lo + step)
        block = np.asarray(scans[lo:hi], dtype=np.float64)
        sectors = block if pooled else laser_sectors(denoise.apply(block), spec)
        states = build_states(sectors, poses[lo:hi], prev_cmds[lo:hi], goals, spec)
        out[lo:hi] = score_states(policy, states, actions[lo:hi], measure, sigma, critic_head, beta, grid_size,
                                  precision, advantage_weight)
    return out


def floor_scores(scores: np.ndarray, floor: float) -> np.ndarray:
    """Per-observation scores softly floored at ``-floor``: log(exp(s) + exp(-floor));
    ``floor`` 0 returns them unchanged (see "Robust scores" in the module docstring)."""
    if floor == 0.0:
        return scores
    return np.logaddexp(np.asarray(scores, dtype=np.float64), -float(floor))
