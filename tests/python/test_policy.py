"""Policy / critic networks and the encoder registry (macronav.models.policy, macronav.models.registry)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from macronav.models.policy import (
    Actor,
    Critic,
    PolicyConfig,
    masked_log_softmax,
    masked_probs_and_log_probs,
    policy_config,
)
from macronav.models.registry import (
    ResNetTokens,
    build_context_branch,
    branch_metadata,
    parse_encoder_spec,
    rebuild_context_branch,
)
from macronav.rl.sac import PolicyModel, obs_to_tensors

pytestmark = pytest.mark.usefixtures("one_thread")

K, F = 10, 7


def random_obs(b: int, t: int, k: int = K, f: int = F, seed: int = 0, context: int | None = None) -> dict:
    rng = np.random.default_rng(seed)
    node_mask = rng.random((b, t, k)) < 0.7
    node_mask[..., 0] = True
    action_mask = node_mask & (rng.random((b, t, k)) < 0.8)
    action_mask[..., 0] = False
    action_mask[..., 1] = True
    node_mask[..., 1] = True
    adjacency = rng.random((b, t, k, k)) < 0.4
    adjacency = adjacency | np.swapaxes(adjacency, -1, -2)
    adjacency &= node_mask[..., :, None] & node_mask[..., None, :]
    obs = {
        "nodes": (rng.standard_normal((b, t, k, f)) * node_mask[..., None]).astype(np.float32),
        "node_mask": node_mask,
        "action_mask": action_mask,
        "adjacency": adjacency,
        "robot_index": np.zeros((b, t), np.int64),
        "goal": rng.uniform(-1, 1, (b, t, 6)).astype(np.float32),
    }
    if context is not None:
        obs["context"] = rng.uniform(-1, 1, (b, t, 1, context, context)).astype(np.float32)
    return obs


def test_masked_softmax_puts_no_mass_on_invalid_actions():
    gen = torch.Generator().manual_seed(0)
    logits = torch.randn(64, 22, generator=gen) * 50.0
    logits[:, 3] = 1e4  # an invalid action with a huge logit must still get exactly 0
    mask = torch.rand(64, 22, generator=gen) < 0.4
    mask[:, 3] = False
    mask[:, 5] = True
    probs, log_probs = masked_probs_and_log_probs(logits, mask)
    assert torch.all(probs[~mask] == 0.0)
    assert torch.all(log_probs[~mask] == 0.0)
    torch.testing.assert_close(probs.sum(-1), torch.ones(64))
    # matches a softmax over the valid entries computed by hand
    row = 7
    valid = logits[row][mask[row]]
    torch.testing.assert_close(probs[row][mask[row]], torch.softmax(valid, 0))
    assert torch.isinf(masked_log_softmax(logits, mask)[~mask]).all()


def test_masked_softmax_padding_rows_are_finite_and_inputs_untouched():
    logits = torch.randn(3, 5)
    mask = torch.tensor([[True, False, False, False, False], [False] * 5, [True] * 5])
    before_logits, before_mask = logits.clone(), mask.clone()
    probs, log_probs = masked_probs_and_log_probs(logits, mask)
    assert torch.equal(logits, before_logits) and torch.equal(mask, before_mask)
    assert torch.all(probs[1] == 0) and torch.isfinite(log_probs).all()
    assert probs[0, 0] == 1.0


def test_gradient_never_reaches_invalid_logits():
    logits = torch.randn(4, 6, requires_grad=True)
    mask = torch.tensor([[1, 1, 0, 0, 1, 0]] * 4, dtype=torch.bool)
    probs, log_probs = masked_probs_and_log_probs(logits, mask)
    q = torch.randn(4, 6)
    (probs * (0.3 * log_probs - q)).sum().backward()
    assert torch.all(logits.grad[~mask] == 0)
    assert torch.any(logits.grad[mask] != 0)


@pytest.mark.parametrize("context", [None, 16])
def test_actor_and_critic_shapes(context):
    pc = policy_config("small", num_layers=1)
    branch = build_context_branch("resnet18", preset="small", context_size=32) if context else None
    obs = obs_to_tensors(random_obs(2, 3, context=32 if context else None))
    model = PolicyModel(pc, F, K, 32, branch)
    logits, (h, c) = model(obs)
    assert logits.shape == (2, 3, K) and h.shape == (1, 2, pc.embed_dim)
    critic = Critic(pc, F, branch.out_dim if branch else None)
    q, _ = critic(obs, model.context_tokens(obs))
    assert q.shape == (2, 3, K) and torch.isfinite(q).all()


def test_padding_nodes_do_not_change_valid_outputs():
    torch.manual_seed(0)
    actor = Actor(policy_config("small"), F, None).eval()
    obs = random_obs(2, 4, seed=1)
    a = obs_to_tensors(obs)
    changed = dict(obs)
    changed["nodes"] = obs["nodes"] + 100.0 * (~obs["node_mask"])[..., None]  # garbage only on padding
    b = obs_to_tensors(changed)
    with torch.no_grad():
        la, _ = actor(a, None)
        lb, _ = actor(b, None)
    valid = a["action_mask"]
    torch.testing.assert_close(la[valid], lb[valid])


@pytest.mark.parametrize("arch", ["paper", "nodemap"])
def test_adjacency_restricts_node_attention(arch):
    """With one layer and adjacency on, a node's embedding depends only on itself and its neighbours (node-to-map
    attention reads tokens that no node changes)."""
    torch.manual_seed(0)
    actor = Actor(PolicyConfig(embed_dim=32, num_layers=1, num_heads=4, arch=arch), F, None).eval()
    obs = random_obs(1, 1, seed=2)
    obs["node_mask"][:] = True
    obs["adjacency"][:] = False
    obs["adjacency"][0, 0, 2, 3] = obs["adjacency"][0, 0, 3, 2] = True
    t = obs_to_tensors(obs)
    tokens = torch.randn(1, 5, 32) if arch == "nodemap" else None
    with torch.no_grad():
        z = actor.trunk.encode_nodes(t["nodes"][:, 0], t["node_mask"][:, 0], t["adjacency"][:, 0], tokens)
        changed = t["nodes"].clone()
        changed[0, 0, 5] += 3.0  # node 5 is connected to nobody
        z2 = actor.trunk.encode_nodes(changed[:, 0], t["node_mask"][:, 0], t["adjacency"][:, 0], tokens)
    others = [i for i in range(K) if i != 5]
    torch.testing.assert_close(z[0, others], z2[0, others])
    assert not torch.allclose(z[0, 5], z2[0, 5])


def test_sequence_unroll_matches_step_by_step_acting():
    torch.manual_seed(0)
    model = PolicyModel(policy_config("small"), F, K, 16, None).eval()
    obs = random_obs(1, 6, seed=3)
    with torch.no_grad():
        full, _ = model(obs_to_tensors(obs))
        state = None
        for t in range(6):
            step_obs = {k: v[:, t : t + 1] for k, v in obs.items()}
            logits, state = model(obs_to_tensors(step_obs), state)
            torch.testing.assert_close(logits[0, 0], full[0, t], rtol=1e-5, atol=1e-5)


def test_sampled_actions_are_always_valid():
    model = PolicyModel(policy_config("small"), F, K, 16, None)
    obs = {k: v[0, 0] for k, v in random_obs(1, 1, seed=4).items()}
    valid = set(np.flatnonzero(obs["action_mask"]))
    gen = torch.Generator().manual_seed(0)
    seen = {model.act(obs, None, greedy=False, generator=gen)[0] for _ in range(300)}
    assert seen <= valid and len(seen) > 1
    assert model.act(obs, None, greedy=True)[0] in valid


# ---------------------------------------------------------------------------------------------- registry


def test_parse_encoder_spec():
    assert parse_encoder_spec("none").kind == "none"
    assert parse_encoder_spec("ssl:a/b.pt").path == "a/b.pt"
    assert parse_encoder_spec("resnet34").path is None
    assert str(parse_encoder_spec("file:/x/y.pt")) == "file:/x/y.pt"
    for bad in ("", "dino", "ssl", "file:", "none:x", "vit-scratch:y"):
        with pytest.raises(ValueError):
            parse_encoder_spec(bad)


@pytest.mark.parametrize("depth,expected", [(18, 11_170_240), (34, 21_278_400)])
def test_resnet_parameter_counts_match_the_published_models(depth, expected):
    # torchvision: resnet18 11,689,512 / resnet34 21,797,672 parameters; minus the classifier (513,000) and two of
    # the three input channels of conv1 (2 * 64 * 7 * 7 = 6,272).
    model = ResNetTokens(depth, 64)
    assert sum(p.numel() for p in model.parameters()) == expected
    assert model(torch.zeros(2, 1, 64, 64)).shape == (2, 4, 512)
    assert model.num_tokens == 4


def test_resnet_labels_are_honest_and_imagenet_file_loads(tmp_path):
    random_branch = build_context_branch("resnet18", preset="small", context_size=64)
    assert "random init" in random_branch.label and "ImageNet" not in random_branch.label
    # A torchvision-format state dict: 3-channel conv1 and a classifier head.
    donor = ResNetTokens(18, 64)
    state = {k: v.clone() for k, v in donor.state_dict().items()}
    rgb = torch.randn(64, 3, 7, 7)
    state["conv1.weight"] = rgb
    state["fc.weight"] = torch.zeros(1000, 512)
    state["fc.bias"] = torch.zeros(1000)
    path = tmp_path / "resnet18-imagenet.pth"
    torch.save(state, path)
    branch = build_context_branch(f"resnet18:{path}", preset="small", context_size=64)
    assert "ImageNet weights" in branch.label
    assert isinstance(branch.encoder, ResNetTokens) and branch.encoder.depth == 18
    torch.testing.assert_close(branch.encoder.conv1.weight, rgb.sum(1, keepdim=True))
    torch.testing.assert_close(branch.encoder.layer3[0].conv1.weight, donor.layer3[0].conv1.weight)
    # The loaded encoder computes what the saved RGB network computes on the grey map given as three equal channels.
    donor.conv1 = torch.nn.Conv2d(3, 64, 7, 2, 3, bias=False)
    with torch.no_grad():
        donor.conv1.weight.copy_(rgb)
    torch.manual_seed(0)
    x = torch.randn(2, 1, 64, 64)
    donor.eval(), branch.eval()
    with torch.no_grad():
        torch.testing.assert_close(branch(x), donor(x.expand(-1, 3, -1, -1)))
    torch.save({"conv1.weight": torch.randn(64, 3, 7, 7)}, tmp_path / "partial.pth")
    with pytest.raises(ValueError, match="does not match"):
        build_context_branch(f"resnet18:{tmp_path / 'partial.pth'}", preset="small", context_size=64)
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(Exception):
        build_context_branch(f"resnet18:{tmp_path / 'junk.pth'}", preset="small", context_size=64)


class _TinyTokens(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.proj = torch.nn.Conv2d(1, 12, 4, 4)

    def forward(self, x):
        return self.proj(x).flatten(2).transpose(1, 2)


def test_file_encoder_round_trips_through_metadata(tmp_path):
    path = tmp_path / "enc.pt"
    torch.jit.save(torch.jit.script(_TinyTokens()), path)
    branch = build_context_branch(f"file:{path}", preset="small", context_size=16, freeze=True)
    assert branch.out_dim == 12 and branch.frozen and "frozen" in branch.label
    assert not any(p.requires_grad for p in branch.parameters())
    rebuilt = rebuild_context_branch(branch_metadata(branch))
    rebuilt.load_state_dict(branch.state_dict())
    x = torch.randn(2, 1, 16, 16)
    torch.testing.assert_close(rebuilt(x), branch(x))
    with pytest.raises(FileNotFoundError):
        build_context_branch(f"file:{tmp_path / 'missing.pt'}", preset="small", context_size=16)


def test_file_encoder_state_dict_and_legacy_module_bytes(tmp_path):
    # a {"recipe", "state_dict"} file rebuilds the named architecture with its weights (loaded weights-only)
    source = build_context_branch("resnet18", preset="small", context_size=32)
    torch.save({"recipe": dict(source.recipe), "state_dict": source.encoder.state_dict()}, tmp_path / "sd.pt")
    branch = build_context_branch(f"file:{tmp_path / 'sd.pt'}", preset="small", context_size=32)
    assert branch.recipe == source.recipe
    assert isinstance(branch.encoder, ResNetTokens) and branch.encoder.depth == 18
    torch.manual_seed(0)
    x = torch.randn(2, 1, 32, 32)
    source.eval(), branch.eval()
    with torch.no_grad():
        torch.testing.assert_close(branch(x), source(x))
    torch.save({"recipe": {"kind": "module-bytes"}, "state_dict": {}}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="state-dict encoder file must hold"):
        build_context_branch(f"file:{tmp_path / 'bad.pt'}", preset="small", context_size=32)
    torch.save(_TinyTokens(), tmp_path / "pickled.pt")  # a pickled module is refused, never unpickled
    with pytest.raises(ValueError, match="pickled nn.Module files are refused"):
        build_context_branch(f"file:{tmp_path / 'pickled.pt'}", preset="small", context_size=16)
    # checkpoints written before the "torchscript" recipe stored TorchScript under "module-bytes": still loaded
    torch.jit.save(torch.jit.script(_TinyTokens()), tmp_path / "enc.pt")
    ts = build_context_branch(f"file:{tmp_path / 'enc.pt'}", preset="small", context_size=16)
    meta = branch_metadata(ts)
    legacy = {**meta, "recipe": {"kind": "module-bytes"}, "module_bytes": meta.pop("torchscript")}
    rebuilt = rebuild_context_branch(legacy)
    rebuilt.load_state_dict(ts.state_dict())
    x = torch.randn(2, 1, 16, 16)
    torch.testing.assert_close(rebuilt(x), ts(x))


def test_frozen_branch_stays_in_eval_mode():
    branch = build_context_branch("resnet18", preset="small", context_size=32, freeze=True)
    branch.train()
    assert not branch.encoder.training


def _vit_models():
    try:
        from macronav import models

        return models if hasattr(models, "build_encoder") and hasattr(models, "save_encoder") else None
    except ImportError:
        return None


@pytest.mark.skipif(_vit_models() is None, reason="macronav.models has no ViT encoder yet")
def test_vit_scratch_and_ssl_branches(tmp_path):
    models = _vit_models()
    S = models.build_encoder("small").input_size  # the preset's context side
    scratch = build_context_branch("vit-scratch", preset="small", context_size=S)
    assert "random init" in scratch.label and scratch.recipe["kind"] == "vit-config"
    torch.manual_seed(1)
    pretrained = models.build_encoder("small")
    path = tmp_path / "encoder.pt"
    models.save_encoder(pretrained, path)
    ssl = build_context_branch(f"ssl:{path}", preset="small", context_size=S)
    assert "pre-trained" in ssl.label and not ssl.frozen
    x = torch.rand(2, 1, S, S) * 2 - 1
    pretrained.eval(), ssl.eval()
    with torch.no_grad():
        torch.testing.assert_close(ssl(x), pretrained(x))
        rebuilt = rebuild_context_branch(branch_metadata(ssl))  # no access to the file needed
        rebuilt.load_state_dict(ssl.state_dict())
        rebuilt.eval()
        torch.testing.assert_close(rebuilt(x), pretrained(x))
    with pytest.raises(ValueError, match="px"):
        build_context_branch(f"ssl:{path}", preset="small", context_size=32)


# ---------------------------------------------------------------------------------------------- nodemap trunk


def test_token_grid_positions_are_patch_centres_in_the_context_frame():
    from macronav.models.policy import token_grid_positions

    xy = token_grid_positions(4)  # 2 x 2 grid, row-major, rows along +y
    torch.testing.assert_close(xy, torch.tensor([[-0.5, -0.5], [0.5, -0.5], [-0.5, 0.5], [0.5, 0.5]]))
    assert torch.all(token_grid_positions(5) == 0)  # no square layout: no positions


@pytest.mark.parametrize("arch", ["nodemap", "paper"])
def test_nodes_read_the_map_only_in_the_nodemap_trunk(arch):
    torch.manual_seed(0)
    actor = Actor(PolicyConfig(embed_dim=32, num_layers=2, num_heads=4, arch=arch), F, 16).eval()
    t = obs_to_tensors(random_obs(1, 1, seed=5))
    tokens = torch.randn(1, 1, 16, 16)
    with torch.no_grad():
        tk = actor.trunk.token_set(t, tokens, 1)
        z = actor.trunk.encode_nodes(t["nodes"][:, 0], t["node_mask"][:, 0], t["adjacency"][:, 0], tk)
        tokens2 = tokens.clone()
        tokens2[0, 0, 3] += 2.0  # one map token changes
        tk2 = actor.trunk.token_set(t, tokens2, 1)
        z2 = actor.trunk.encode_nodes(t["nodes"][:, 0], t["node_mask"][:, 0], t["adjacency"][:, 0], tk2)
        goal = dict(t)
        goal["goal"] = t["goal"] + 0.5
        l1, _ = actor(t, tokens)
        l2, _ = actor(goal, tokens)
    valid = t["node_mask"][0, 0]
    if arch == "nodemap":
        assert tk.shape == (1, 17, 32)  # 16 map tokens and the goal token
        assert not torch.allclose(z[0, valid], z2[0, valid])  # every valid node sees the changed token
        assert (z[0, valid] - z2[0, valid]).abs().sum(-1).min() > 0
        assert not torch.allclose(l1, l2)  # the goal token matters
    else:
        torch.testing.assert_close(z, z2)  # the paper's nodes never see the map
        torch.testing.assert_close(l1, l2)  # and there is no goal token


def test_nodemap_logits_are_equivariant_to_node_order():
    torch.manual_seed(0)
    actor = Actor(PolicyConfig(embed_dim=32, num_layers=2, num_heads=4), F, 16).eval()
    obs = random_obs(1, 1, seed=6)
    obs["node_mask"][:] = True
    obs["action_mask"][:] = True
    perm = np.random.default_rng(0).permutation(K)
    permuted = {k: v for k, v in obs.items()}
    for key in ("nodes", "node_mask", "action_mask"):
        permuted[key] = obs[key][:, :, perm]
    permuted["adjacency"] = obs["adjacency"][:, :, perm][:, :, :, perm]
    permuted["robot_index"] = np.full_like(obs["robot_index"], int(np.flatnonzero(perm == 0)[0]))
    tokens = torch.randn(1, 1, 16, 16)
    with torch.no_grad():
        a, _ = actor(obs_to_tensors(obs), tokens)
        b, _ = actor(obs_to_tensors(permuted), tokens)
    torch.testing.assert_close(a[..., perm], b, rtol=1e-4, atol=1e-5)


def test_classical_prior_adds_beta_times_belief_progress_to_the_logits():
    from macronav.envs.config import NODE_FEATURE_SETS

    f_ext = len(NODE_FEATURE_SETS["extended"])
    progress = NODE_FEATURE_SETS["extended"].index("belief_progress")
    obs = obs_to_tensors(random_obs(2, 3, f=f_ext, seed=4))
    torch.manual_seed(0)
    plain = Actor(policy_config("small", num_layers=1), f_ext, None)
    torch.manual_seed(0)
    with_prior = Actor(policy_config("small", num_layers=1, prior_weight=4.0), f_ext, None)
    base, _ = plain(obs, None)
    logits, _ = with_prior(obs, None)
    torch.testing.assert_close(logits, base + 4.0 * obs["nodes"][..., progress])
    # the weight is learnt (through log β) and is one of the head's parameters, with the pointer's query and key
    assert any(p is with_prior.log_prior_weight for p in with_prior.head_parameters())
    assert len(with_prior.head_parameters()) == len(plain.head_parameters()) + 1
    logits.sum().backward()
    assert with_prior.log_prior_weight.grad is not None and with_prior.log_prior_weight.grad.abs() > 0
    # a large β makes the untrained greedy choice the valid node of greatest belief progress
    strong = Actor(policy_config("small", num_layers=1, prior_weight=100.0), f_ext, None)
    greedy = masked_log_softmax(strong(obs, None)[0], obs["action_mask"]).argmax(-1)
    best = obs["nodes"][..., progress].masked_fill(~obs["action_mask"], -torch.inf).argmax(-1)
    assert torch.equal(greedy, best)
    with pytest.raises(ValueError, match="extended node features"):
        Actor(policy_config("small", prior_weight=1.0), F, None)
    for bad in (-1.0, float("nan"), 1e3, True, "3"):
        with pytest.raises(ValueError, match="prior_weight"):
            PolicyConfig(prior_weight=bad)
    assert PolicyConfig.from_dict({k: v for k, v in PolicyConfig().to_dict().items() if k != "prior_weight"}) \
        .prior_weight == 0.0  # checkpoints from before the field: no prior


def test_optimistic_prior_scores_the_planners_detour_with_its_tie_break():
    from macronav.envs.config import NODE_FEATURE_SETS
    from macronav.models.policy import PRIOR_TIE

    names = NODE_FEATURE_SETS["extended"]
    f_ext = len(names)
    scale = 8.0
    torch.manual_seed(0)
    actor = Actor(policy_config("small", num_layers=1, prior_weight=50.0, prior_kind="optimistic",
                                prior_step_scale=scale), f_ext, None)
    # Four nodes, in belief_progress units (2 local radii): the robot (no step, no progress); one on the shortest
    # path (step 0.5, progress 0.5: no detour); one further along it (0.8, 0.8); one off the path with more
    # progress than the first but a detour of 0.3 (step 0.9, progress 0.6).
    step = np.array([0.0, 0.5, 0.8, 0.9])
    progress = np.array([0.0, 0.5, 0.8, 0.6])
    nodes = torch.zeros(1, 1, 4, f_ext)
    nodes[..., names.index("context_x")] = torch.tensor(step / scale * 0.6, dtype=torch.float32)
    nodes[..., names.index("context_y")] = torch.tensor(-step / scale * 0.8, dtype=torch.float32)
    nodes[..., names.index("belief_progress")] = torch.tensor(progress, dtype=torch.float32)
    score = actor.prior_score(nodes)[0, 0]
    torch.testing.assert_close(score, torch.tensor((1 + PRIOR_TIE) * progress - step, dtype=torch.float32),
                               rtol=1e-5, atol=1e-5)
    # on-path nodes tie on the detour and the one furthest along wins; the robot node and the detour lose
    assert int(score.argmax()) == 2 and score[3] < score[1] and score[0] < score[1]
    # the progress prior would take the off-path node over the first on-path one
    plain = Actor(policy_config("small", num_layers=1, prior_weight=50.0), f_ext, None)
    assert plain.prior_score(nodes)[0, 0, 3] > plain.prior_score(nodes)[0, 0, 1]
    # the logits add β · score; the reference policy of prior_kl uses the initial, fixed β
    obs = obs_to_tensors(random_obs(1, 2, f=f_ext, seed=9))
    torch.manual_seed(1)
    base = Actor(policy_config("small", num_layers=1), f_ext, None)
    torch.manual_seed(1)
    planner = Actor(policy_config("small", num_layers=1, prior_weight=3.0, prior_kind="optimistic",
                                  prior_step_scale=scale), f_ext, None)
    torch.testing.assert_close(planner(obs, None)[0], base(obs, None)[0] + 3.0 * planner.prior_score(obs["nodes"]))
    with torch.no_grad():
        planner.log_prior_weight.fill_(0.0)
    torch.testing.assert_close(planner.initial_prior_logits(obs["nodes"]), 3.0 * planner.prior_score(obs["nodes"]))
    with pytest.raises(ValueError, match="prior_kind"):
        PolicyConfig(prior_kind="astar")
    with pytest.raises(ValueError, match="prior_step_scale"):
        PolicyConfig(prior_weight=1.0, prior_kind="optimistic")
    for bad in (-1.0, float("nan"), True):
        with pytest.raises(ValueError, match="prior_step_scale"):
            PolicyConfig(prior_step_scale=bad)
    old = {k: v for k, v in PolicyConfig(prior_weight=2.0).to_dict().items() if not k.startswith("prior_")}
    assert PolicyConfig.from_dict(old).prior_kind == "progress"  # checkpoints from before the field
