"""The ViT context encoder: presets, shapes, attention, padding, and loading it alone from a checkpoint."""

import math

import numpy as np
import pytest
import torch

from macronav.models import ContextEncoder, EncoderConfig, build_encoder, load_encoder, save_encoder
from macronav.models.encoder import Attention, patchify, sincos_2d, unpatchify

torch.set_num_threads(1)


def tiny(**kw) -> ContextEncoder:
    torch.manual_seed(0)
    return ContextEncoder(EncoderConfig(input_size=32, patch_size=4, dim=32, depth=2, heads=2, **kw))


def test_small_preset_shapes_and_attributes():
    enc = build_encoder("small")
    assert (enc.input_size, enc.patch_size, enc.num_tokens, enc.out_dim) == (128, 8, 256, 64)
    out = enc(torch.zeros(2, 1, 128, 128))
    assert out.shape == (2, 256, 64) and torch.isfinite(out).all()


def test_paper_preset_sizes_and_parameter_count():
    enc = build_encoder("paper")
    c = enc.config
    assert (c.input_size, c.patch_size, c.dim, c.depth, c.heads, c.mlp_ratio) == (224, 8, 512, 6, 4, 2.0)
    assert enc.num_tokens == 784 and enc.out_dim == 512
    trainable, fixed = enc.count_parameters()
    # per block: qkv 512*1536+1536, proj 512*512+512, FFN 512*1024+1024 + 1024*512+512, two LayerNorms 4*512
    block = 512 * 1536 + 1536 + 512 * 512 + 512 + 512 * 1024 + 1024 + 1024 * 512 + 512 + 4 * 512
    base = 64 * 512 + 512 + 6 * block
    assert trainable == base + 784 * 512 and fixed == 0  # learnable positions: 13.05 M (paper: 13.1 M)
    print(f"paper preset: {trainable:,} trainable parameters (learnable positions)")
    sin = build_encoder("paper", pos_embed="sincos")
    assert sin.count_parameters() == (base, 784 * 512)  # 12.65 M trainable + 0.40 M fixed table
    print(f"paper preset, sin-cos positions: {base:,} trainable + {784 * 512:,} fixed")


def test_positional_encoding_kinds():
    learn, fixed = tiny(), tiny(pos_embed="sincos")
    assert isinstance(learn.pos, torch.nn.Parameter) and learn.pos.requires_grad
    assert not isinstance(fixed.pos, torch.nn.Parameter) and "pos" in dict(fixed.named_buffers())
    table = sincos_2d(8, 32)
    assert table.shape == (64, 32)
    assert len({tuple(np.round(r, 5)) for r in table.numpy()}) == 64  # every position distinct
    torch.testing.assert_close(fixed.pos[0], table)


@pytest.mark.parametrize("norm", ["post", "pre"])
def test_forward_is_embed_plus_position_then_blocks(norm):
    enc = tiny(norm=norm)
    x = torch.rand(3, 1, 32, 32) * 2 - 1
    manual = enc.proj(patchify(x, 4)) + enc.pos
    for blk in enc.blocks:
        if norm == "post":  # the paper's equations
            manual = blk.norm1(manual + blk.attn(manual))
            manual = blk.norm2(manual + blk.mlp(manual))
        else:
            manual = manual + blk.attn(blk.norm1(manual))
            manual = manual + blk.mlp(blk.norm2(manual))
    if norm == "pre":
        manual = enc.norm(manual)
    torch.testing.assert_close(enc(x), manual)


def test_sdpa_attention_matches_explicit_softmax():
    torch.manual_seed(1)
    attn = Attention(32, 4)
    x = torch.randn(2, 10, 32)
    valid = torch.ones(2, 10, dtype=torch.bool)
    valid[1, 7:] = False
    w = attn.weights(x, valid)
    q, k, v = attn._qkv(x)
    expected = attn.proj((w @ v).transpose(1, 2).reshape(2, 10, 32))
    torch.testing.assert_close(attn(x, valid), expected, atol=1e-5, rtol=1e-5)
    assert torch.allclose(w.sum(-1), torch.ones(2, 4, 10))
    assert (w[1, :, :, 7:] == 0).all()


def test_padding_is_never_attended():
    enc = tiny()
    seq = torch.randn(1, 12, 32)
    padded = torch.cat([seq, torch.randn(1, 5, 32) * 100], dim=1)
    valid = torch.tensor([[True] * 12 + [False] * 5])
    torch.testing.assert_close(enc.encode(padded, valid)[:, :12], enc.encode(seq), atol=1e-5, rtol=1e-5)


def test_patchify_round_trip_and_layout():
    x = torch.arange(2 * 32 * 32, dtype=torch.float32).reshape(2, 1, 32, 32)
    p = patchify(x, 4)
    assert p.shape == (2, 64, 16)
    # patch 9 is row 1, col 1 of the 8 x 8 patch grid: pixels [4:8, 4:8], row-major inside
    torch.testing.assert_close(p[1, 9], x[1, 0, 4:8, 4:8].reshape(-1))
    torch.testing.assert_close(unpatchify(p, 4), x)


def test_last_attention_shape_and_rows_sum_to_one():
    enc = tiny()
    att = enc.last_attention(torch.rand(2, 1, 32, 32))
    assert att.shape == (2, 2, 64, 64)
    torch.testing.assert_close(att.sum(-1), torch.ones(2, 2, 64))


def test_bad_inputs_raise_clear_errors():
    enc = tiny()
    with pytest.raises(ValueError, match=r"images must have shape \(B, 1, 32, 32\)"):
        enc(torch.zeros(1, 1, 64, 64))
    with pytest.raises(TypeError, match="floating-point"):
        enc(torch.zeros(1, 1, 32, 32, dtype=torch.int64))
    with pytest.raises(ValueError, match="patch_size"):
        EncoderConfig(input_size=30, patch_size=4)
    with pytest.raises(ValueError, match="heads"):
        EncoderConfig(dim=30, heads=4)
    with pytest.raises(ValueError, match="pos_embed"):
        EncoderConfig(pos_embed="rope")
    with pytest.raises(ValueError, match="preset"):
        build_encoder("huge")


def test_save_and_load_encoder_alone(tmp_path):
    enc = tiny()
    path = tmp_path / "enc.pt"
    save_encoder(enc, path)
    back = load_encoder(path)
    assert back.config == enc.config
    x = torch.rand(2, 1, 32, 32)
    torch.testing.assert_close(back(x), enc(x))
    with pytest.raises(ValueError, match="does not match the expected"):
        load_encoder(path, expect=EncoderConfig())


def test_load_encoder_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        load_encoder(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint at all" * 10)
    with pytest.raises(ValueError, match="junk.pt.*not a readable checkpoint") as err:
        load_encoder(junk)
    assert "not a torch checkpoint file: it starts with b'not '" in str(err.value) and "()" not in str(err.value)
    text = tmp_path / "passwd.pt"  # torch itself says only "IndexError: list index out of range" on this one
    text.write_text("root:x:0:0:root:/root:/bin/bash\n")
    with pytest.raises(ValueError, match="passwd.pt.*not a torch checkpoint file: it starts with b'root'"):
        load_encoder(text)
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="empty.pt.*an empty file"):
        load_encoder(empty)
    from macronav.models.checkpoint import read_checkpoint

    legacy = tmp_path / "legacy.pt"  # torch < 1.6's pickle-stream format still passes the header check
    torch.save({"a": torch.ones(2)}, legacy, _use_new_zipfile_serialization=False)
    torch.testing.assert_close(read_checkpoint(legacy)["a"], torch.ones(2))
    good = tmp_path / "good.pt"
    save_encoder(tiny(), good)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(ValueError, match="truncated.pt"):
        load_encoder(truncated)
    listing = tmp_path / "list.pt"
    torch.save([1, 2, 3], listing)
    with pytest.raises(ValueError, match="not a MacroNav checkpoint"):
        load_encoder(listing)
    no_encoder = tmp_path / "noenc.pt"
    torch.save({"format": "x"}, no_encoder)
    with pytest.raises(ValueError, match="no encoder section"):
        load_encoder(no_encoder)


def test_load_encoder_rejects_weights_that_do_not_fit_the_config(tmp_path):
    data = torch.load(_saved(tmp_path), weights_only=True)
    data["encoder"]["config"]["dim"] = 64  # config claims a wider model than the weights
    bad = tmp_path / "mismatch.pt"
    torch.save(data, bad)
    with pytest.raises(ValueError, match="mismatch.pt.*shape"):
        load_encoder(bad)
    data = torch.load(_saved(tmp_path), weights_only=True)
    data["encoder"]["config"]["depth"] = 3
    torch.save(data, bad)
    with pytest.raises(ValueError, match="missing"):
        load_encoder(bad)
    data = torch.load(_saved(tmp_path), weights_only=True)
    data["encoder"]["config"]["colour"] = "red"
    torch.save(data, bad)
    with pytest.raises(ValueError, match="unknown EncoderConfig fields"):
        load_encoder(bad)


def _saved(tmp_path):
    path = tmp_path / "saved.pt"
    if not path.exists():
        save_encoder(tiny(), path)
    return path


def test_sincos_requires_dim_divisible_by_four():
    with pytest.raises(ValueError, match="divisible by 4"):
        sincos_2d(4, 30)
    table = sincos_2d(4, 8)  # [sin(row), cos(row), sin(col), cos(col)], 2 channels each
    assert math.isclose(float(table[0, 2]), 1.0) and math.isclose(float(table[0, 0]), 0.0)
    assert math.isclose(float(table[5, 4]), math.sin(1.0), rel_tol=1e-6)  # patch 5 = row 1, col 1


def test_previous_64px_small_encoders_still_load(tmp_path):
    """Encoders pre-trained on the previous 64 px / 51.2 m context (P = 4) carry their config and load unchanged."""
    from macronav.models import small_config

    old = ContextEncoder(small_config(input_size=64, patch_size=4))
    path = tmp_path / "old.pt"
    save_encoder(old, path)
    back = load_encoder(path)
    assert (back.config.input_size, back.config.patch_size, back.num_tokens) == (64, 4, 256)
    x = torch.rand(1, 1, 64, 64) * 2 - 1
    torch.testing.assert_close(back(x), old(x))
    assert build_encoder("small").config.input_size == 128  # the preset itself moved to the new context
