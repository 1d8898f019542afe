"""SPM, FOV and MAE losses: only masked patches count, no leakage, position once, learnable tokens, uniform sampling."""

import numpy as np
import pytest
import torch

from macronav.models import ContextEncoder, EncoderConfig
from macronav.ssl.tasks import TASKS, SSLModel, TaskConfig, TaskMasks, make_masks, masked_mse
from macronav.ssl.train import PretrainConfig, step_task

torch.set_num_threads(1)
GRID = 8


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    enc = ContextEncoder(EncoderConfig(input_size=32, patch_size=4, dim=32, depth=2, heads=2))
    return SSLModel(enc, TaskConfig(decoder_dim=16, decoder_depth=1, decoder_heads=2)).eval()


def maps(b=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randint(-1, 2, (b, 1, 32, 32), generator=g)).float()


def patch_pixels(mask_row: np.ndarray) -> torch.Tensor:
    """(N,) patch mask -> (32, 32) pixel mask."""
    return torch.from_numpy(np.kron(mask_row.reshape(GRID, GRID), np.ones((4, 4))).astype(bool))


def perturb(x: torch.Tensor, patch_mask: np.ndarray, amount=0.7) -> torch.Tensor:
    out = x.clone()
    for i in range(x.shape[0]):
        px = patch_pixels(patch_mask[i])
        out[i, 0][px] = out[i, 0][px] * -1 + amount
    return out


def test_masked_mse_matches_its_definition_and_ignores_unmasked():
    torch.manual_seed(0)
    pred, target = torch.randn(3, 10, 16), torch.randn(3, 10, 16)
    mask = torch.rand(3, 10) < 0.4
    expected = ((pred - target) ** 2).mean(-1)[mask].mean()
    torch.testing.assert_close(masked_mse(pred, target, mask), expected)
    t2, p2 = target.clone(), pred.clone()
    t2[~mask] = 1e6
    p2[~mask] = float("nan")
    torch.testing.assert_close(masked_mse(p2, t2, mask), expected)
    with pytest.raises(ValueError, match="selects no patch"):
        masked_mse(pred, target, torch.zeros(3, 10, dtype=torch.bool))


@pytest.mark.parametrize("task", TASKS)
def test_loss_depends_only_on_masked_targets(model, task):
    x = maps()
    m = make_masks(task, 4, GRID, model.config, np.random.default_rng(1))
    with torch.no_grad():
        base, _ = model.task_loss(task, x, m, x)
        same, _ = model.task_loss(task, x, m, perturb(x, ~m.predict))
        other, _ = model.task_loss(task, x, m, perturb(x, m.predict))
    assert float(same) == pytest.approx(float(base), rel=0, abs=0)
    assert abs(float(other) - float(base)) > 1e-3


@pytest.mark.parametrize("task", TASKS)
def test_hidden_input_never_leaks_into_predictions(model, task):
    """Inputs at masked (and, for FOV, dropped) patches cannot change what the model predicts."""
    x = maps(seed=3)
    m = make_masks(task, 4, GRID, model.config, np.random.default_rng(2))
    with torch.no_grad():
        p1 = model.predict(task, x, m)
        p2 = model.predict(task, perturb(x, ~m.visible), m)
        p3 = model.predict(task, perturb(x, m.visible), m)
    sel = torch.from_numpy(m.predict)
    assert torch.equal(p1[sel], p2[sel])  # bit for bit: hidden content never enters
    assert (p1[sel] - p3[sel]).abs().max() > 1e-6  # visible content does matter


def test_spm_with_nothing_masked_is_the_plain_encoder(model):
    """Position is added exactly once: SPM without masks equals head(encoder(x))."""
    x = maps()
    n = GRID * GRID
    m = TaskMasks("spm", np.zeros((4, n), bool), np.ones((4, n), bool))
    with torch.no_grad():
        torch.testing.assert_close(model.predict("spm", x, m), model.spm_head(model.encoder(x)))


def test_fov_padding_gives_the_same_result_as_one_sample_at_a_time(model):
    x = maps(6, seed=4)
    m = make_masks("fov", 6, GRID, model.config, np.random.default_rng(5))
    assert len(set(m.visible.sum(1) + m.predict.sum(1))) > 1  # lengths differ: padding is exercised
    with torch.no_grad():
        batch = model.predict("fov", x, m)
        for i in range(6):
            one = TaskMasks("fov", m.predict[i : i + 1], m.visible[i : i + 1])
            single = model.predict("fov", x[i : i + 1], one)
            sel = torch.from_numpy(m.predict[i])
            torch.testing.assert_close(batch[i][sel], single[0][sel], atol=1e-5, rtol=1e-5)


def test_fov_with_full_core_equals_plain_encoder(model):
    x = maps()
    n = GRID * GRID
    m = TaskMasks("fov", np.zeros((4, n), bool), np.ones((4, n), bool))
    with torch.no_grad():
        torch.testing.assert_close(model.predict("fov", x, m), model.fov_head(model.encoder(x)))


def test_mae_encoder_sees_only_visible_tokens_with_position_once(model, monkeypatch):
    x = maps()
    m = make_masks("mae", 4, GRID, model.config, np.random.default_rng(6))
    seen = {}
    original = model.mae_decoder.forward

    def spy(tokens, restore):
        seen["tokens"], seen["restore"] = tokens, restore
        return original(tokens, restore)

    monkeypatch.setattr(model.mae_decoder, "forward", spy)
    with torch.no_grad():
        model.predict("mae", x, m)
        assert seen["tokens"].shape == (4, GRID * GRID - 48, 32)  # 25% of 64 visible
        full = model.encoder.embed(x) + model.encoder.pos
        for i in range(4):
            idx = torch.from_numpy(np.nonzero(m.visible[i])[0])
            torch.testing.assert_close(seen["tokens"][i], model.encoder.encode(full[i : i + 1, idx])[0], atol=1e-5, rtol=1e-5)
        # restore puts visible tokens back at their positions
        order = torch.argsort(seen["restore"][0])
        assert set(order[:16].tolist()) == set(np.nonzero(m.visible[0])[0].tolist())


def test_mask_tokens_are_learnable_and_distinct(model):
    x = maps()
    for task, token in (("spm", model.spm_token), ("fov", model.fov_token), ("mae", model.mae_decoder.mask_token)):
        model.zero_grad()
        m = make_masks(task, 4, GRID, model.config, np.random.default_rng(7))
        loss, _ = model.task_loss(task, x, m)
        loss.backward()
        assert token.requires_grad and token.grad is not None and token.grad.abs().sum() > 0
    assert not torch.equal(model.spm_token, model.fov_token)
    model.zero_grad()


def test_task_sampling_is_uniform():
    cfg = PretrainConfig(seed=123)
    draws = [step_task(s, cfg) for s in range(6000)]
    counts = np.array([draws.count(t) for t in TASKS])
    chi2 = float(((counts - 2000) ** 2 / 2000).sum())
    assert chi2 < 13.8, counts  # chi-square, 2 dof, p = 0.001
    # and no task follows itself more or less often than chance (independent draws)
    repeats = np.mean([a == b for a, b in zip(draws, draws[1:])])
    assert abs(repeats - 1 / 3) < 0.03
    two = PretrainConfig(seed=1, tasks=("spm", "mae"))
    assert {step_task(s, two) for s in range(50)} == {"spm", "mae"}


def test_make_masks_rejects_unknown_task(model):
    with pytest.raises(ValueError, match="task must be one of"):
        make_masks("jigsaw", 2, GRID, model.config, np.random.default_rng(0))
