"""TD3 itself: one update moves the networks the expected way, seeding reproduces, the
combined critic layer trains, checkpoints load safely, and the train_td3 CLI works."""

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from gr_drl_ros.core.state import StateSpec
from gr_drl_ros.core.td3 import TD3, ModelLoadError, ReplayBuffer, TD3Config, load_policy

SPEC = StateSpec()
CFG = TD3Config(hidden1=32, hidden2=32, batch_size=16)


def _filled_buffer(seed=0, n=200):
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(SPEC.dim, 2, n, seed=seed)
    for i in range(n):
        buf.add(rng.random(SPEC.dim), rng.uniform(-1, 1, 2), rng.normal(), rng.random(SPEC.dim), i % 7 == 0)
    return buf


def _params(m):
    return [p.detach().clone() for p in m.parameters()]


def test_one_update_moves_critic_then_actor_with_delay_and_targets_by_tau():
    agent = TD3(SPEC, CFG, seed=1)
    buf = _filled_buffer()
    batch = buf.sample(CFG.batch_size)
    a0, c0 = _params(agent.actor), _params(agent.critic)
    ta0, tc0 = _params(agent.actor_target), _params(agent.critic_target)

    out = agent.update(batch)  # update 1: critic only (policy_delay = 2)
    assert "actor_loss" not in out and np.isfinite(out["critic_loss"])
    assert any(not torch.equal(a, b) for a, b in zip(c0, _params(agent.critic)))
    assert all(torch.equal(a, b) for a, b in zip(a0, _params(agent.actor)))
    assert all(torch.equal(a, b) for a, b in zip(tc0, _params(agent.critic_target)))

    out = agent.update(batch)  # update 2: actor step and Polyak update of both targets
    assert "actor_loss" in out
    assert any(not torch.equal(a, b) for a, b in zip(a0, _params(agent.actor)))
    tau = CFG.tau
    for old, net, new in zip(ta0, _params(agent.actor), _params(agent.actor_target)):
        torch.testing.assert_close(new, (1 - tau) * old + tau * net)
    for old, net, new in zip(tc0, _params(agent.critic), _params(agent.critic_target)):
        torch.testing.assert_close(new, (1 - tau) * old + tau * net)


def test_combined_critic_layer_is_trained():
    # the public code the paper follows froze this layer by building it from .weight.data
    agent = TD3(SPEC, CFG, seed=0)
    w0 = agent.critic.c1.weight.detach().clone()
    agent.update(_filled_buffer().sample(CFG.batch_size))
    assert not torch.equal(w0, agent.critic.c1.weight)


def test_critic_loss_falls_on_a_fixed_batch():
    # no actor or target updates and no smoothing noise: the critic regresses a fixed target
    agent = TD3(SPEC, TD3Config(hidden1=32, hidden2=32, batch_size=64, policy_delay=10**9,
                                policy_noise=0.0), seed=0)
    batch = _filled_buffer(n=64).sample(64)
    first = agent.update(batch)["critic_loss"]
    for _ in range(500):
        last = agent.update(batch)["critic_loss"]
    assert last < 0.5 * first


def test_same_seed_same_result():
    def run(seed):
        agent = TD3(SPEC, CFG, seed=seed)
        buf = _filled_buffer(seed=3)
        for _ in range(5):
            agent.update(buf.sample(CFG.batch_size))
        return _params(agent.actor) + _params(agent.critic)

    a, b, c = run(7), run(7), run(8)
    assert all(torch.equal(x, y) for x, y in zip(a, b))
    assert any(not torch.equal(x, y) for x, y in zip(a, c))


def test_checkpoint_round_trip(tmp_path):
    agent = TD3(SPEC, CFG, seed=0)
    agent.save(tmp_path / "m.pt", {"note": "x"})
    pol = load_policy(tmp_path / "m.pt")
    s = np.random.default_rng(0).random((4, SPEC.dim)).astype(np.float32)
    np.testing.assert_allclose(pol.act(s), agent.act(s))
    assert pol.spec == SPEC and pol.cfg == CFG and pol.extra == {"note": "x"}


class _Evil:
    def __reduce__(self):
        return (exec, ("open('/tmp/gr_drl_ros_pwned', 'w').write('x')",))


@pytest.mark.parametrize("case", ["missing", "garbage", "truncated", "wrong_format", "mismatch", "pickle_code"])
def test_bad_model_files_give_clear_errors(tmp_path, case):
    p = tmp_path / "bad.pt"
    if case == "garbage":
        p.write_bytes(b"this is not a checkpoint")
    elif case == "truncated":
        TD3(SPEC, CFG).save(p)
        p.write_bytes(p.read_bytes()[:200])
    elif case == "wrong_format":
        torch.save({"weights": torch.zeros(3)}, p)
    elif case == "mismatch":
        ck = TD3(SPEC, CFG).checkpoint()
        ck["td3"]["hidden1"] = 64  # weights are 32 wide
        torch.save(ck, p)
    elif case == "pickle_code":
        with open(p, "wb") as f:
            pickle.dump({"format": _Evil()}, f)
    with pytest.raises(ModelLoadError) as e:
        load_policy(p)
    assert str(p) in str(e.value)
    assert not Path("/tmp/gr_drl_ros_pwned").exists()


def test_train_cli_tiny_run_writes_a_loadable_checkpoint(tmp_path):
    exe = Path(sys.executable).parent / "train_td3"
    r = subprocess.run([str(exe), "--total-steps", "400", "--start-steps", "100", "--eval-every", "200",
                        "--eval-episodes", "2", "--hidden1", "16", "--hidden2", "16", "--batch-size", "16",
                        "--max-episode-steps", "50", "--runs", str(tmp_path / "runs"),
                        "--out", str(tmp_path / "best.pt"), "--no-progress"],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "best eval success" in r.stdout
    pol = load_policy(tmp_path / "best.pt")
    assert pol.cfg.hidden1 == 16 and pol.extra["step"] in (200, 400)
    run = tmp_path / "runs" / "seed0"
    rows = (run / "log.csv").read_text().splitlines()
    assert rows[0].startswith("step,") and len(rows) == 3  # header + 2 evaluations
    assert (run / "curve.png").stat().st_size > 1000


def test_train_cli_rejects_a_bad_config(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("total_stepz: 10\n")
    exe = Path(sys.executable).parent / "train_td3"
    r = subprocess.run([str(exe), "--config", str(cfg)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "total_stepz" in r.stderr


@pytest.mark.parametrize("net,key,value", [("actor", "l1.weight", float("nan")),
                                           ("critic", "c2.bias", float("inf")),
                                           ("critic", "q1.weight", float("-inf"))])
def test_non_finite_weights_are_refused_naming_the_tensor(tmp_path, net, key, value):
    # a NaN weight made every posterior NaN; the loader must refuse the file, naming the tensor
    ck = TD3(SPEC, CFG).checkpoint()
    ck[net][key].view(-1)[3] = value
    p = tmp_path / "nan.pt"
    torch.save(ck, p)
    with pytest.raises(ModelLoadError) as e:
        load_policy(p)
    assert str(p) in str(e.value) and f"{net}.{key}" in str(e.value) and "non-finite" in str(e.value)


@pytest.mark.parametrize("field,value", [("hidden1", 10**7), ("hidden2", 0), ("hidden1", 2.5)])
def test_absurd_layer_sizes_are_refused_before_allocating(tmp_path, field, value):
    ck = TD3(SPEC, CFG).checkpoint()
    ck["td3"][field] = value
    p = tmp_path / "big.pt"
    torch.save(ck, p)
    with pytest.raises(ModelLoadError, match=f"td3.{field}"):
        load_policy(p)


def test_evaluate_bag_refuses_a_nan_model_instead_of_scoring_it(tmp_path):
    # before: a NaN model gave NaN posteriors, reported as a plain wrong answer
    ck = torch.load(Path(__file__).resolve().parents[1] / "models" / "gr_drl_td3.pt", weights_only=True)
    ck["critic"]["q1.weight"].view(-1)[0] = float("nan")
    p = tmp_path / "nan.pt"
    torch.save(ck, p)
    exe = Path(sys.executable).parent / "evaluate"
    bag = Path(__file__).resolve().parents[1] / "bags" / "static_G3"
    r = subprocess.run([str(exe), "bag", str(bag), "--model", str(p), "--json"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert "critic.q1.weight" in r.stderr and "non-finite" in r.stderr and r.stdout == ""


class _CriticWantingFullSpeed(torch.nn.Module):
    """Q = 100 a_1 for both heads: the actor's gradient always asks for more speed."""

    def __init__(self):
        super().__init__()
        self.bias = torch.nn.Parameter(torch.zeros(1))

    def forward(self, s, a):
        q = 100.0 * a[..., :1] + self.bias
        return q, q


@pytest.mark.parametrize("penalty", [0.0, 0.05])
def test_preactivation_penalty_keeps_the_actor_out_of_tanh_saturation(penalty):
    # the stand-still-and-spin collapse: pre-activations far into saturation, zero gradient
    from gr_drl_ros.training.agent import TrainingTD3

    agent = TrainingTD3(SPEC, TD3Config(hidden1=32, hidden2=32, batch_size=32, lr_actor=1e-2, policy_delay=1),
                        seed=0, preact_penalty=penalty)
    agent.critic = agent.critic_target = _CriticWantingFullSpeed()
    batch = _filled_buffer().sample(32)
    for _ in range(400):
        out = agent.update(batch)
    u = agent.preactivation(batch[0])[:, 0]
    if penalty == 0.0:
        assert u.mean() > 8  # plain TD3 drives deep into saturation
    else:
        assert 2.0 < u.mean() < 5.0 and out["preact_abs"] < 5.0  # near full speed, slope kept


def test_train_runs_from_a_test_with_tiny_numbers_on_the_world_family(tmp_path):
    from gr_drl_ros.training.train import config_from_dict, train

    cfg = config_from_dict({"total_steps": 300, "start_steps": 100, "eval_every": 150, "eval_episodes": 2,
                            "max_episode_steps": 40, "hidden1": 16, "hidden2": 16, "batch_size": 16,
                            "reward_turn": 0.3, "seed": 4})
    summary = train(cfg, tmp_path, progress=False)
    pol = load_policy(tmp_path / "best.pt")
    tc = pol.extra["train_config"]
    assert tc["worlds"] == [["family", 1.0]] and tc["td3"]["hidden1"] == 16 and tc["reward"]["turn"] == 0.3
    assert {e["world"] for e in pol.extra["eval"]} == {"family_validation_static", "family_validation_dynamic"}
    assert summary["env_steps"] == 300 and summary["updates"] == 200
    header = (tmp_path / "log.csv").read_text().splitlines()[0]
    assert "preact_abs" in header and "eval_success_family_validation_dynamic" in header
