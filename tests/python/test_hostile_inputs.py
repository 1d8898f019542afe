"""Hostile and careless inputs (issue 12): each class goes through the core, the file readers, the command line and the
checkpoint loaders, each in its own subprocess, and must end without a signal, within a time bound, with one clear
error (the command line: one line ``macronav: error: ...`` on stderr and exit code 2). No file may run code.
"""

from __future__ import annotations

import json
import os
import re
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
TIME_LIMIT_S = 120  # generous on the shared 2-core machine; a hang is what this catches


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "MACRONAV_TRACEBACK"}
    env.update({"OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}, **extra)
    return env


def run_cli(args: list[str], cwd: Path, timeout: float = TIME_LIMIT_S, **env: str) -> subprocess.CompletedProcess:
    """``macronav ARGS`` in a subprocess (killed after ``timeout``, which fails the test)."""
    cmd = [sys.executable, "-c", "import sys; from macronav.cli import main; sys.exit(main(sys.argv[1:]))", *args]
    try:
        return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=_env(**env))
    except subprocess.TimeoutExpired:
        pytest.fail(f"macronav {' '.join(args)}: no exit within {timeout} s (hang)")


def assert_one_error_line(proc: subprocess.CompletedProcess, fragment: str = "") -> str:
    """Exit 2, no signal, no traceback, exactly one ``macronav: error:`` line (containing ``fragment``)."""
    assert proc.returncode >= 0, f"killed by signal {-proc.returncode}: {proc.stderr[-2000:]}"
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    errors = [line for line in proc.stderr.splitlines() if line.startswith("macronav: error:")]
    assert proc.returncode == 2, f"exit {proc.returncode}\nstdout: {proc.stdout[-1500:]}\nstderr: {proc.stderr[-1500:]}"
    assert len(errors) == 1, proc.stderr[-3000:]
    assert fragment.lower() in errors[0].lower(), errors[0]
    return errors[0]


def run_py(code: str, cwd: Path, timeout: float = TIME_LIMIT_S) -> str:
    """Runs ``code`` in a fresh interpreter; returns its stdout. Fails on a signal, a non-zero exit or a hang."""
    try:
        proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, capture_output=True, text=True,
                              timeout=timeout, env=_env())
    except subprocess.TimeoutExpired:
        pytest.fail(f"no exit within {timeout} s (hang):\n{code}")
    assert proc.returncode >= 0, f"killed by signal {-proc.returncode}:\n{code}\n{proc.stderr[-2000:]}"
    assert proc.returncode == 0, f"{code}\n{proc.stderr[-3000:]}"
    return proc.stdout


# A snippet for run_py: call f(), print "ERROR <type>: <message>" for the expected exception types, else "OK".
EXPECT = """
def expect(f, *types):
    try:
        f()
    except types as exc:
        print(f"ERROR {type(exc).__name__}: {exc}")
        return
    print("OK")
"""


def errors_of(out: str) -> list[str]:
    lines = out.strip().splitlines()
    assert lines and all(line.startswith("ERROR ") for line in lines), out
    return lines


# ---------------------------------------------------------------------------------------------------- code execution


def _evil_pickle(path: Path, marker: Path, wrap=None) -> None:
    """A .pt file whose unpickling would create ``marker`` (a stand-in for any shell command)."""
    code = f"""
import torch
class Evil:
    def __reduce__(self):
        return (exec, ("open({str(marker)!r}, 'w').write('pwned')",))
obj = {{"format": "macronav-sac-v1", "kind": "policy", "payload": Evil()}}
{wrap or ''}
torch.save(obj, {str(path)!r})
"""
    subprocess.run([sys.executable, "-c", code], check=True, timeout=TIME_LIMIT_S, env=_env())
    assert not marker.exists()


@pytest.fixture()
def evil(tmp_path):
    marker = tmp_path / "MARKER"
    path = tmp_path / "evil.pt"
    _evil_pickle(path, marker)
    return path, marker


def test_crafted_checkpoint_runs_nothing_through_eval_and_demo(evil, tmp_path):
    path, marker = evil
    proc = run_cli(["eval", "--policy", f"checkpoint:{path}", "--episodes", "procedural:1", "--workers", "2",
                    "--no-progress", "--out", str(tmp_path / "e")], tmp_path)
    assert_one_error_line(proc, str(path))
    assert "weights_only" in proc.stderr or "not a readable checkpoint" in proc.stderr
    proc = run_cli(["demo", "--policy", f"checkpoint:{path}", "--episodes", "1", "--workers", "1",
                    "--map-size", "160x120", "--compare", "none", "--out", str(tmp_path / "d")], tmp_path)
    assert_one_error_line(proc, str(path))
    assert not marker.exists()


def test_plain_demo_ignores_checkpoints_in_the_current_directory(evil, tmp_path):
    path, marker = evil
    (tmp_path / "checkpoints").mkdir()
    path.rename(tmp_path / "checkpoints" / "small-ssl.pt")
    proc = run_cli(["demo", "--episodes", "1", "--workers", "1", "--map-size", "160x120", "--compare", "none",
                    "--out", str(tmp_path / "d")], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert not marker.exists()
    policy_line = next(line for line in proc.stdout.splitlines() if line.startswith("policy:"))
    assert str(tmp_path) not in policy_line  # the package's own file, never ./checkpoints
    assert "checkpoint:" in policy_line and "package" in policy_line, policy_line


def test_demo_fallback_is_loud(tmp_path):
    # the package's checkpoint made unloadable: the demo still runs, and says so on stderr
    code = EXPECT + """
import sys
from pathlib import Path
import macronav.evaluation.demo as demo
bad = Path(sys.argv[1]) / "broken.pt"
bad.write_bytes(b"not a checkpoint")
demo.find_checkpoint = lambda: bad
print(demo.best_policy())
"""
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True,
                          timeout=TIME_LIMIT_S, env=_env())
    assert proc.returncode == 0, proc.stderr
    assert "'optimistic'" in proc.stdout and "FALLBACK" in proc.stdout
    assert "WARNING" in proc.stderr and "broken.pt" in proc.stderr


def test_crafted_file_runs_nothing_through_train_encoders(evil, tmp_path):
    path, marker = evil
    for spec in (f"file:{path}", f"ssl:{path}", f"resnet18:{path}"):
        proc = run_cli(["train", "--encoder", spec, "--maps", "procedural", "--steps", "1",
                        "--out", str(tmp_path / f"run-{spec.split(':')[0]}")], tmp_path)
        assert_one_error_line(proc, str(path))
        assert not marker.exists(), spec


def test_crafted_last_pt_runs_nothing_through_train_resume(evil, tmp_path):
    path, marker = evil
    run = tmp_path / "run"
    run.mkdir()
    path.rename(run / "last.pt")
    proc = run_cli(["train", "--resume", "--out", str(run), "--steps", "1"], tmp_path)
    assert not marker.exists()
    assert_one_error_line(proc, "last.pt")


def test_pickled_module_bytes_in_a_checkpoint_run_nothing(tmp_path):
    """A policy checkpoint whose encoder is embedded as pickled-module bytes (the old "module-bytes" recipe)."""
    marker = tmp_path / "MARKER"
    ckpt = tmp_path / "bytes.pt"
    code = f"""
import io, torch
from macronav.rl.sac import PolicyModel
torch.save(torch.load({str(REPO / 'checkpoints' / 'small-ssl.pt')!r}, weights_only=True), {str(ckpt)!r})
data = torch.load({str(ckpt)!r}, weights_only=True)
class Evil:
    def __reduce__(self):
        return (exec, ("open({str(marker)!r}, 'w').write('pwned')",))
buf = io.BytesIO()
torch.save(Evil(), buf)
data["model"]["branch"]["recipe"] = {{"kind": "module-bytes"}}
data["model"]["branch"]["module_bytes"] = buf.getvalue()
torch.save(data, {str(ckpt)!r})
"""
    subprocess.run([sys.executable, "-c", code], check=True, timeout=TIME_LIMIT_S, env=_env())
    proc = run_cli(["eval", "--policy", f"checkpoint:{ckpt}", "--episodes", "procedural:1", "--workers", "1",
                    "--no-progress", "--out", str(tmp_path / "e")], tmp_path)
    assert_one_error_line(proc, "TorchScript")
    assert not marker.exists()


@pytest.mark.parametrize("mutation, fragment", [
    ('data["model"]["policy_config"]["num_layers"] = 10**7', "num_layers"),  # minutes to build, even on meta
    ('data["model"]["policy_config"]["embed_dim"] = 60000', "disagree"),  # terabytes of weights
    ('data["model"]["branch"]["recipe"]["config"]["dim"] = 50000', "disagree"),
    ('data["model"]["node_features"] = "x"', "malformed"),
    ('data["policy_state"] = [1, 2]', "not a state dict"),
])
def test_checkpoint_metadata_bombs_are_refused_before_building(tmp_path, mutation, fragment):
    ckpt = tmp_path / "bomb.pt"
    code = f"""
import torch
data = torch.load({str(REPO / 'checkpoints' / 'small-ssl.pt')!r}, weights_only=True)
{mutation}
torch.save(data, {str(ckpt)!r})
"""
    subprocess.run([sys.executable, "-c", code], check=True, timeout=TIME_LIMIT_S, env=_env())
    proc = run_cli(["eval", "--policy", f"checkpoint:{ckpt}", "--episodes", "procedural:1", "--workers", "1",
                    "--no-progress"], tmp_path, timeout=60)
    assert_one_error_line(proc, fragment)


@pytest.mark.parametrize("field, value, fragment", [("dim", 60000, "config expects"), ("depth", 10**6, "depth")])
def test_encoder_file_config_bombs_are_refused(tmp_path, field, value, fragment):
    enc = tmp_path / "enc.pt"
    code = f"""
import torch
data = torch.load({str(REPO / 'checkpoints' / 'encoder-small.pt')!r}, weights_only=True)
data["encoder"]["config"][{field!r}] = {value!r}
torch.save(data, {str(enc)!r})
"""
    subprocess.run([sys.executable, "-c", code], check=True, timeout=TIME_LIMIT_S, env=_env())
    proc = run_cli(["train", "--encoder", f"ssl:{enc}", "--maps", "procedural", "--steps", "1",
                    "--out", str(tmp_path / "run")], tmp_path, timeout=90)
    assert_one_error_line(proc, fragment)


def test_shipped_checkpoints_load_weights_only(tmp_path):
    out = run_py(f"""
import glob, torch
from macronav.rl.agent import load_policy
paths = sorted(glob.glob({str(REPO / 'checkpoints' / 'small-*.pt')!r}))
assert len(paths) >= 3, paths
for p in paths:
    torch.load(p, map_location="cpu", weights_only=True)
    load_policy(p)
print("loaded", len(paths))
""", tmp_path)
    assert out.startswith("loaded")


# ------------------------------------------------------------------------------------------------------------ crash


@pytest.mark.parametrize("big", [1e154, -1e300, 1e13])
def test_knn_huge_coordinates_are_value_errors_for_every_method(tmp_path, big):
    out = run_py(EXPECT + f"""
import numpy as np
from macronav import core
pts = np.array([[1.0, 1.0], [{big!r}, 2.0], [3.0, 3.0]] + [[float(i), 5.0] for i in range(300)])
grid = np.zeros((8, 8), np.int8)
for method in ("brute", "kdtree", "auto"):
    expect(lambda: core.knn_neighbours(pts, 2, method), ValueError)
    expect(lambda: core.knn_graph(pts, 2, grid, method), ValueError)
""", tmp_path)
    lines = errors_of(out)
    assert len(lines) == 6 and all("coordinate beyond" in line for line in lines), out


def test_bindings_refuse_complex_strings_and_none(tmp_path):
    out = run_py(EXPECT + """
import numpy as np
from macronav import core
grid = np.zeros((10, 10), np.int8)
expect(lambda: core.knn_neighbours(np.array([[1 + 2j, 1], [2, 2]]), 1), TypeError)
expect(lambda: core.knn_neighbours(np.array([["1", "2"], ["3", "4"]]), 1), TypeError)
expect(lambda: core.line_of_sight(grid, (1 + 1j, 1), (2, 2)), TypeError)
expect(lambda: core.line_of_sight(grid, ("1", "1"), (2, 2)), TypeError)
expect(lambda: core.distance_to_obstacle(grid, None), TypeError)
expect(lambda: core.distance_to_obstacle(grid, True, None), TypeError)
expect(lambda: core.geodesic_field(grid, (5, 5), None), TypeError)
expect(lambda: core.simulate_scan(grid, grid.copy(), (5.5, 5.5), 3.0, 2**31 - 1), ValueError)
expect(lambda: core.cast_rays(grid, (5.5, 5.5), 3.0, 2**31 - 1), ValueError)
""", tmp_path)
    lines = errors_of(out)
    assert len(lines) == 9, out
    assert "complex" in lines[0] and "dtype <U1" in lines[1], out
    assert "None" in lines[4] and "None" in lines[6], out
    assert "16777216" in lines[7] and "16777216" in lines[8], out  # one beam limit for both


def test_insert_scan_without_hits_scores_every_endpoint(tmp_path):
    # hits=None used to read hit flags from a zero-length buffer: the endpoint scored a miss depending on what
    # memory followed it (reproducibly after importing scipy).
    out = run_py("""
import numpy as np
from scipy import ndimage  # noqa: F401
from macronav.core import insert_scan
bad = 0
for _ in range(50):
    junk = [np.full(64, 255, np.uint8) for _ in range(100)]
    del junk
    lo = np.zeros((6, 10), np.float32)
    insert_scan(lo, (0.5, 2.5), np.array([[8.5, 2.5]]), 50.0, l_hit=1.0, l_miss=-0.25, l_min=-1.0, l_max=2.0)
    bad += lo[2, 8] != 1.0
print("misscored:", bad)
""", tmp_path)
    assert out.strip() == "misscored: 0"


def test_field_maps_are_never_all_walls(tmp_path):
    out = run_py("""
from macronav import core
assert (core.generate_map(40, 30, 1, "field") == 0).any()
walls = sum(not (core.generate_map(20, 20, s, "field") == 0).any() for s in range(100))
print("all-wall maps:", walls)
""", tmp_path)
    assert out.strip() == "all-wall maps: 0"


# ------------------------------------------------------------------------------------------------------ file readers

BILLION_LAUGHS = """image: map.pgm
resolution: 0.05
origin: [0, 0, 0]
a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]
h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]
i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]
"""


def _map_yaml(folder: Path, name: str, image: str, **fields) -> Path:
    meta = {"image": image, "resolution": 0.05, "origin": [0, 0, 0], **fields}
    lines = [f"{k}: {v if not isinstance(v, list) else '[' + ', '.join(map(str, v)) + ']'}" for k, v in meta.items()]
    path = folder / name
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture()
def bad_maps(tmp_path) -> dict[str, tuple[Path, str]]:
    """name -> (map file, fragment its error must contain)."""
    from macronav.maps import GridMap, write_map

    d = tmp_path / "maps"
    d.mkdir()
    write_map(GridMap(np.zeros((4, 4), np.int8)), d / "ok.yaml")
    (d / "laughs.yaml").write_text(BILLION_LAUGHS)
    (d / "deep.yaml").write_text("a: " + "[" * 100_000 + "]" * 100_000 + "\n")
    (d / "tag.yaml").write_text(f"image: !!python/object/apply:os.system ['touch {d}/PWNED']\nresolution: 1\n")
    fifo = d / "fifo.pgm"
    os.mkfifo(fifo)
    huge = d / "huge.pgm"
    with open(huge, "wb") as f:  # sparse: 300 MiB that take no disk and must never be read
        f.write(b"P5\n100 100\n255\n")
        f.truncate(300 << 20)
    header = d / "huge_header.pgm"
    header.write_bytes(b"P5\n1000000 1000000\n255\n" + bytes(16))
    npy = d / "huge.npy"
    with open(npy, "wb") as f:
        np.lib.format.write_array_header_1_0(f, {"descr": "|i1", "fortran_order": False, "shape": (10**6, 10**6)})
    npz_dir = d / "npz"
    npz_dir.mkdir()
    import zipfile

    with zipfile.ZipFile(d / "huge.npz", "w") as z:
        z.write(npy, "grid.npy")
    for name in ("folder.yaml", "folder.png", "folder.npy", "folder.npz"):
        (d / name).mkdir()
    digits = "9" * 400
    return {
        "laughs": (d / "laughs.yaml", "aliases"),
        "deep_yaml": (d / "deep.yaml", "nested too deeply"),
        "python_tag": (d / "tag.yaml", "invalid YAML"),
        "dev_zero": (_map_yaml(d, "zero.yaml", "/dev/zero"), "not a regular file"),
        "fifo": (_map_yaml(d, "fifo.yaml", str(fifo)), "not a regular file"),
        "image_dir": (_map_yaml(d, "imgdir.yaml", str(npz_dir)), "not a regular file"),
        "huge_header": (_map_yaml(d, "header.yaml", str(header)), "more than the limit"),
        "huge_file": (_map_yaml(d, "huge.yaml", str(huge)), "exceeds the limit"),
        "digits_resolution": (_map_yaml(d, "digits.yaml", "ok.pgm", resolution=digits), "'resolution'"),
        "digits_origin": (_map_yaml(d, "digits_origin.yaml", "ok.pgm", origin=[digits, 0, 0]), "'origin'"),
        "npy_header": (npy, "more than"),
        "npz_header": (d / "huge.npz", "more than"),
        "dir_yaml": (d / "folder.yaml", "directory"),
        "dir_png": (d / "folder.png", "not a regular file"),
        "dir_npy": (d / "folder.npy", "directory"),
        "dir_npz": (d / "folder.npz", "directory"),
    }


def test_bad_map_files_are_map_file_errors_naming_the_file(bad_maps, tmp_path):
    cases = {name: str(path) for name, (path, _) in bad_maps.items()}
    out = run_py(EXPECT + f"""
from macronav.maps import MapFileError, read_map
for name, path in {cases!r}.items():
    expect(lambda: read_map(path), MapFileError)
""", tmp_path, timeout=60)
    lines = errors_of(out)
    assert len(lines) == len(bad_maps)
    assert not (tmp_path / "maps" / "PWNED").exists()
    for line, (name, (path, fragment)) in zip(lines, bad_maps.items()):
        assert line.startswith("ERROR MapFileError:"), (name, line)
        assert fragment.lower() in line.lower(), (name, line)
        assert path.name in line or name in ("dev_zero", "fifo", "image_dir", "huge_header", "huge_file"), (name, line)
        assert len(line) < 600, (name, line)


@pytest.mark.parametrize("name", ["laughs", "deep_yaml", "dev_zero", "fifo", "huge_header", "digits_resolution", "npy_header",
                                  "dir_yaml", "dir_png"])
def test_bad_map_files_through_the_cli(bad_maps, tmp_path, name):
    path, fragment = bad_maps[name]
    proc = run_cli(["maps", "show", str(path), "--out", str(tmp_path / "shown.png")], tmp_path, timeout=60)
    assert_one_error_line(proc, fragment)


def test_outputs_never_block_on_a_fifo(tmp_path):
    fifo = tmp_path / "out.png"
    os.mkfifo(fifo)
    proc = run_cli(["maps", "generate", "--out", str(tmp_path), "--count", "1", "--seed", "0", "--width", "40",
                    "--height", "30", "--style", "field"], tmp_path, timeout=60)
    assert proc.returncode == 0, proc.stderr
    os.mkfifo(tmp_path / "field_1.npy")
    proc = run_cli(["maps", "show", str(tmp_path / "field_0.png"), "--out", str(tmp_path / "shown.png")], tmp_path)
    assert proc.returncode == 0, proc.stderr  # a generated map (no start/goal markers) can be shown
    for args in (["maps", "show", str(tmp_path / "field_0.png"), "--out", str(fifo)],
                 ["maps", "generate", "--out", str(tmp_path), "--seed", "1", "--width", "40", "--height", "30",
                  "--style", "field", "--format", "npy"]):
        assert_one_error_line(run_cli(args, tmp_path, timeout=60), "not a regular file")


def test_bad_episode_lists(tmp_path):
    d = tmp_path
    (d / "folder.json").mkdir()
    (d / "garbage.json").write_text("{not json")
    shipped = json.loads((REPO / "benchmarks" / "episodes" / "procedural_test.json").read_text())
    shipped["episodes"] = shipped["episodes"][:1]
    shipped["episodes"][0]["start"] = [int("9" * 400), 1]
    (d / "digits.json").write_text(json.dumps(shipped))
    (d / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    shipped["episodes"][0]["start"] = [10.5, 10.5]
    shipped["episodes"][0]["map"]["width"] = 10**9
    (d / "huge_map.json").write_text(json.dumps(shipped))
    shipped["episodes"][0]["map"] = {"kind": "dungeon", "split": "../../../etc", "index": 0}
    (d / "traversal.json").write_text(json.dumps(shipped))
    os.mkfifo(d / "fifo.json")
    for name, fragment in (("missing.json", "no such file"), ("folder.json", "not a regular file"),
                           ("fifo.json", "not a regular file"),
                           ("huge_map.json", "episode 0: ValueError: map: procedural map size 1000000000"),
                           ("traversal.json", "split 'train' or 'test'"),
                           ("deep.json", "RecursionError"),
                           ("garbage.json", "not a valid episode list"), ("digits.json", "'start'")):
        proc = run_cli(["eval", "--policy", "optimistic", "--episodes", str(d / name), "--workers", "1",
                        "--no-progress"], tmp_path, timeout=60)
        assert_one_error_line(proc, fragment)


# ------------------------------------------------------------------------------------------------- command line


@pytest.mark.parametrize("args, fragment", [
    (["eval", "--policy", "optimistic", "--episodes", "procedural:abc"], "procedural:N"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:-5"], "at least 1"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:3", "--limit", "-1"], "--limit"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:3:-5"], "offset"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:3", "--workers", "0"], "--workers"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:3", "--workers", "100000"],
     "--workers must be <= 256, got 100000"),
    (["demo", "--workers", "100000"], "--workers must be <= 256"),
    (["maps", "generate", "--count", "99999999999", "--out", "{tmp}/m"], "--count must be <= 16777216"),
    (["ssl-data", "--maps", "procedural", "--n", "99999999999", "--out", "{tmp}/s"], "--n must be <= 16777216"),
    (["demo", "--episodes", "99999999999"], "--episodes must be <= 16777216"),
    (["ssl-data", "--maps", "procedural", "--n", "1", "--workers", "999", "--out", "{tmp}/s"], "--workers must be <="),
    (["train", "--workers", "300", "--out", "{tmp}/t"], "--workers must be <= 256"),
    (["train", "--envs-per-worker", "100000", "--out", "{tmp}/t"], "--envs-per-worker must be <= 256"),
    (["train", "--out", "{tmp}/bad.json"], "bad.json: exists and is not a folder"),
    (["train", "--resume", "--out", "{tmp}/textrun"], "not a torch checkpoint file: it starts with b'text'"),
    (["train", "--resume", "--out", "{tmp}/textrun", "--val-list", "{tmp}/bad.json"],
     "textrun/config.json is not a training run's config (TypeError"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:3", "--config", "{tmp}/deep.json"], "deep.json"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:3", "--config", "{tmp}/none.json"], "none.json"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:3", "--config", "{tmp}/bad.json"], "bad.json"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:3", "--config", "{tmp}/list.json"], "JSON object"),
    (["eval", "--policy", "optimistic", "--episodes", "procedural:3", "--config", "{tmp}/inf.json"],
     "sensor_range_m"),
    (["eval", "--policy", "optimistic", "--episodes", "{tmp}/missing.json"], "missing.json"),
    (["eval", "--policy", "optimistc", "--episodes", "procedural:3", "--workers", "2"], "optimistc"),
    (["eval", "--policy", "checkpoint:{tmp}/missing.pt", "--episodes", "procedural:3", "--workers", "2"],
     "missing.pt"),
    (["eval", "--policy", "checkpoint:{tmp}/truncated.pt", "--episodes", "procedural:3", "--workers", "2"],
     "truncated.pt"),
    (["eval", "--policy", "checkpoint:/dev/zero", "--episodes", "procedural:3"], "not a regular file"),
    (["eval", "--policy", "checkpoint:{tmp}/fifo.pt", "--episodes", "procedural:3"], "not a regular file"),
    (["train", "--encoder", "file:{tmp}/fifo.pt", "--out", "{tmp}/t"], "not a regular file"),
    (["demo", "--policy", "checkpoint:{tmp}/missing.pt", "--episodes", "2"], "missing.pt"),
    (["demo", "--map-size", "big"], "--map-size"),
    (["demo", "--episodes", "-3"], "--episodes"),
    (["episodes", "make", "--maps", "bogus", "--out", "{tmp}/l.json"], "bogus"),
    (["maps", "generate", "--out", "{tmp}/m", "--count", "-1"], "--count"),
    (["maps", "generate", "--out", "{tmp}/m", "--width", "0"], "--width"),
    (["maps", "generate", "--out", "{tmp}/m", "--width", str(2**70)], "width"),
    (["maps", "show", str(REPO / "benchmarks" / "episodes" / "procedural_test.json"), "--scale", "100000",
      "--out", "{tmp}/x.png"], "--scale"),
    (["episodes", "make", "--maps", "procedural", "--n", "1", "--min-geodesic", "nan", "--out", "{tmp}/l.json"],
     "--min-geodesic"),
    (["pretrain", "--data", "{tmp}/nonexistent", "--out", "{tmp}/pt"], "nonexistent"),
    (["pretrain", "--steps", "-5", "--out", "{tmp}/pt"], "--steps"),
    (["train", "--encoder", "bogus", "--out", "{tmp}/t"], "bogus"),
    (["train", "--resume", "--out", "{tmp}/t"], "last.pt"),
    (["train", "--steps", "-5", "--out", "{tmp}/t"], "steps"),
    (["train", "--algo", "ppo", "--actor-starts", "5", "--tau", "0.1", "--out", "{tmp}/t"],
     "--tau, --actor-starts: not used (--algo ppo has no such setting)"),
    (["train", "--algo", "td3", "--init-alpha", "0.5", "--out", "{tmp}/t"], "--init-alpha: not used"),
    (["train", "--algo", "td3", "--prior-kl", "0.5", "--out", "{tmp}/t"], "needs prior_weight > 0"),
    (["train", "--algo", "ppo", "--prior-kl", "0.5", "--out", "{tmp}/t"], "needs prior_weight > 0"),
    (["train", "--clip-ratio", "0.1", "--out", "{tmp}/t"], "--clip-ratio: not used (--algo sac"),
    (["train", "--resume", "--lr", "1e-3", "--encoder", "none", "--out", "{tmp}/t"],
     "--encoder, --lr: not used (a resumed run keeps its stored settings"),
    (["ssl-data", "--maps", "procedural", "--n", "-1", "--out", "{tmp}/s"], "--n"),
    (["frobnicate"], "invalid choice"),
    (["eval"], "required"),
])
def test_cli_mistakes_print_one_line_and_exit_2(tmp_path, args, fragment):
    (tmp_path / "bad.json").write_text("{nope")
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "inf.json").write_text('{"sensor_range_m": Infinity}')
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    os.mkfifo(tmp_path / "fifo.pt")
    (tmp_path / "textrun").mkdir()
    (tmp_path / "textrun" / "last.pt").write_text("text, not a training state")
    (tmp_path / "textrun" / "config.json").write_text("[1]")
    (tmp_path / "truncated.pt").write_bytes((REPO / "checkpoints" / "small-none.pt").read_bytes()[:5000])
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    proc = run_cli(args, tmp_path)
    assert_one_error_line(proc, fragment.replace("{tmp}", str(tmp_path)))
    assert not (tmp_path / "m").exists() or not any((tmp_path / "m").iterdir())


def test_report_on_bad_folders(tmp_path):
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "episodes.csv").write_text("a,b\n1,2\n")
    for folder, fragment in (("junk", "not an episodes.csv"), ("missing", "no such file")):
        cmd = [sys.executable, "-m", "macronav.evaluation.report", str(tmp_path / folder)]
        proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=TIME_LIMIT_S, env=_env())
        assert_one_error_line(proc, fragment)


def test_navconfig_bounds(tmp_path):
    out = run_py(EXPECT + """
from macronav.envs import NavConfig
for bad in (dict(context_size=10**5), dict(num_candidates=10**7), dict(resolution=1e-9),
            dict(sensor_range_m=float("inf")), dict(sensor_range_m=float("nan")), dict(n_beams=2**31 - 1),
            dict(map_width=10**6), dict(knn_k=True), dict(min_goal_distance_m=float("inf")),
            dict(map_width=40, map_height=30)):  # no goal 10 m away fits: reset would search forever
    expect(lambda: NavConfig(**bad), ValueError)
NavConfig()  # the defaults are valid
""", tmp_path)
    lines = errors_of(out)
    assert len(lines) == 10, out
    for line, name in zip(lines, ("context_size", "num_candidates", "resolution", "sensor_range_m", "sensor_range_m",
                                  "n_beams", "map_width", "knn_k", "min_goal_distance_m", "diagonal")):
        assert name in line, (name, line)


# ------------------------------------------------------------------------------------------------------------- hangs


def _evaluate_with_faulty_worker(tmp_path: Path, fault: str, **options) -> str:
    """Runs a 4-episode evaluation on 2 workers whose ``_work`` first runs ``fault`` (Python, sees ``index``);
    returns the printed EvaluationError."""
    code = f"""
import os, signal, time
import macronav.evaluation.runner as runner
from macronav.envs import NavConfig

real_work = runner._work
def work(index):
    {fault}
    return real_work(index)
runner._work = work  # inherited by the forked workers
options = runner.EvalOptions(policy="greedy", nav_config=NavConfig(map_width=120, map_height=90,
                             min_goal_distance_m=4.0, max_steps=4, procedural_seed_offset=500_000),
                             episode_indices=[0, 1, 2, 3], workers=2, progress=False, **{options!r})
try:
    runner.evaluate(options)
except runner.EvaluationError as exc:
    print(f"ERROR {{exc}}")
"""
    return run_py(code, tmp_path, timeout=90)


def test_a_killed_worker_fails_the_evaluation_naming_its_episode(tmp_path):
    out = _evaluate_with_faulty_worker(tmp_path, "if index == 1: os.kill(os.getpid(), signal.SIGKILL)")
    assert out.startswith("ERROR episode 1: the worker process died (killed by signal 9)"), out


def test_a_silent_worker_times_out(tmp_path):
    out = _evaluate_with_faulty_worker(tmp_path, "if index == 2: time.sleep(3600)", episode_timeout_s=8.0)
    assert out.startswith("ERROR episode 2: no answer from its worker after 8 s"), out


def test_a_failing_episode_is_named(tmp_path):
    out = _evaluate_with_faulty_worker(tmp_path, "if index == 3: raise RuntimeError('boom')")
    assert out.startswith("ERROR episode 3: RuntimeError: boom"), out


# ------------------------------------------------------------------------------------------------------ atomic writes


def test_atomic_write_mode_cleanup_and_stale_temps(tmp_path):
    from macronav._atomic import atomic_write

    old = os.umask(0o022)
    try:
        with atomic_write(tmp_path / "a.bin") as f:
            f.write(b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.bin").stat().st_mode) == 0o644
    os.chmod(tmp_path / "a.bin", 0o640)  # a replaced file keeps its mode
    with atomic_write(tmp_path / "a.bin") as f:
        f.write(b"y")
    assert stat.S_IMODE((tmp_path / "a.bin").stat().st_mode) == 0o640
    with pytest.raises(RuntimeError), atomic_write(tmp_path / "a.bin") as f:
        f.write(b"partial")
        raise RuntimeError("crash mid-write")
    assert (tmp_path / "a.bin").read_bytes() == b"y"
    # a temp file left by a killed writer (dead pid in its name) goes with the next write
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".a.bin.{int(dead.stdout)}.abc123.tmp"
    stale.write_bytes(b"old")
    with atomic_write(tmp_path / "a.bin") as f:
        f.write(b"z")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]


def test_atomic_write_fsyncs_file_and_folder(tmp_path, monkeypatch):
    import macronav._atomic as atomic

    synced = []
    real_fsync = os.fsync

    def fsync(fd):
        synced.append(stat.S_ISDIR(os.fstat(fd).st_mode))
        real_fsync(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    with atomic.atomic_write(tmp_path / "b.txt", "w") as f:
        f.write("x")
    assert synced == [False, True]  # the data, then the folder holding the rename


# ------------------------------------------------------------------------------------- episode lists and the env


def _dungeon_folder(folder: Path, n: int = 2) -> None:
    from macronav.maps import GridMap
    from macronav.maps.files import write_dungeon

    folder.mkdir(parents=True)
    grid = np.zeros((80, 160), np.int8)
    grid[:4], grid[-4:], grid[:, :4], grid[:, -4:] = 100, 100, 100, 100
    for i in range(n):
        g = grid.copy()
        g[10:30, 70 + 5 * i : 75 + 5 * i] = 100
        write_dungeon(folder / f"{i}.png", GridMap(g), (20.0, 40.0), (140.0, 40.0))


def test_episode_lists_from_a_folder_are_portable_and_checked(tmp_path):
    maps = tmp_path / "data" / "mymaps"
    _dungeon_folder(maps)
    lists = tmp_path / "lists"
    lists.mkdir()
    proc = run_cli(["episodes", "make", "--maps", str(maps), "--n", "2", "--out", str(lists / "mine.json")], tmp_path)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((lists / "mine.json").read_text())
    source = doc["episodes"][0]["map"]
    assert source["kind"] == "file" and source["path"] == "../data/mymaps/0.png" and len(source["sha256"]) == 64
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    args = ["eval", "--policy", "optimistic", "--episodes", str(lists / "mine.json"), "--workers", "1",
            "--no-progress", "--limit", "1", "--pngs", "0", "--gif", "-1", "--out", str(tmp_path / "out")]
    proc = run_cli(args, elsewhere, MACRONAV_DUNGEON_ROOT=str(tmp_path / "nowhere"))
    assert proc.returncode == 0, proc.stderr
    # the same list moved together with its maps still works; a changed or missing map is a clear error
    (maps / "0.png").write_bytes((maps / "1.png").read_bytes())
    assert_one_error_line(run_cli(args, elsewhere), "differs from the one the episode list was made with")
    (maps / "0.png").unlink()
    assert_one_error_line(run_cli(args, elsewhere), "0.png: map file named by the episode list not found")


def test_shipped_episode_lists_still_load(tmp_path):
    out = run_py(f"""
from macronav.maps.episodes import load_episodes
for name in ("procedural_test", "procedural_val", "dungeon_test"):
    eps = load_episodes({str(REPO / 'benchmarks' / 'episodes')!r} + "/" + name + ".json")
    assert len(eps) >= 150, (name, len(eps))
print(load_episodes({str(REPO / 'benchmarks' / 'episodes' / 'procedural_test.json')!r})[0].load_map().grid.shape)
""", tmp_path)
    assert out.strip() == "(480, 640)"


def test_import_macronav_registers_the_env_and_its_defaults_pass_check_env(tmp_path):
    out = run_py("""
import gymnasium as gym
import macronav
from gymnasium.utils.env_checker import check_env
env = gym.make("macronav/Nav-v0")
check_env(env.unwrapped, skip_render_check=True)
print("ok", env.unwrapped.config.record_timings)
""", tmp_path)
    assert out.strip() == "ok False"


@pytest.mark.parametrize("text, fragment", [
    ("a: [\n", "invalid YAML"),
    ("x: &a [1]\ny: *a\n", "aliases"),
    ("macronav:\n  ros__parameters: [1, 2]\n", "must be a mapping"),
    ("rate_hz: fast\n", "rate_hz = 'fast': must be a number"),
    ("rate_hz: -1\n", "rate_hz = -1: must be >= 0"),
    ("rate_hz: .inf\n", "must be finite"),
    ("goal_tolerance_m: 0\n", "goal_tolerance_m = 0: must be > 0"),
    ("max_decisions: 2.5\n", "must be an integer"),
    ("max_decisions: 0\n", "must be >= 1"),
    ("seed: true\n", "seed = True: must be a number"),
    ("map_topic: 5\n", "must be a string"),
    ("frame_id: ''\n", "must not be empty"),
    ("[1, 2]\n", "expected a mapping"),
])
def test_bad_ros_parameter_files_name_the_file_and_the_parameter(tmp_path, text, fragment):
    from macronav.deploy.ros_node import load_params

    path = tmp_path / "params.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match="params.yaml") as err:
        load_params(path)
    assert fragment in str(err.value)


def test_ros_parameter_files_must_be_regular_and_small(tmp_path):
    from macronav.deploy.ros_node import load_params

    with pytest.raises(ValueError, match="is a directory"):
        load_params(tmp_path)
    os.mkfifo(tmp_path / "fifo.yaml")
    with pytest.raises(ValueError, match="not a regular file"):
        load_params(tmp_path / "fifo.yaml")
    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * (2 << 20))
    with pytest.raises(ValueError, match="exceeds the limit"):
        load_params(big)
    with pytest.raises(FileNotFoundError, match="missing.yaml"):
        load_params(tmp_path / "missing.yaml")
    ok = tmp_path / "ok.yaml"
    ok.write_text("rate_hz: 2\npose_topic: ''\nmax_decisions: 10\n")
    params = load_params(ok)
    assert params == {"rate_hz": 2.0, "pose_topic": "", "max_decisions": 10}
    assert isinstance(params["rate_hz"], float)  # ROS declares rate_hz a double: an int would be refused


def test_ros_cli_bad_parameter_file_is_one_line(tmp_path):
    pytest.importorskip("rclpy")
    (tmp_path / "bad.yaml").write_text("a: [\n")
    proc = run_cli(["ros", "--policy", "optimistic", "--params", str(tmp_path / "bad.yaml")], tmp_path)
    assert_one_error_line(proc, "bad.yaml: invalid YAML")


@pytest.fixture(scope="module")
def exported_policy(tmp_path_factory):
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from macronav.deploy.export import export_checkpoint

    out = tmp_path_factory.mktemp("exported") / "policy"
    export_checkpoint(REPO / "checkpoints" / "small-none.pt", out)
    return out


def _mutated_export(exported_policy, tmp_path, manifest=None, onnx_bytes=None, fifo=False):
    import shutil

    folder = tmp_path / "policy"
    shutil.copytree(exported_policy, folder)
    data = json.loads((folder / "macronav-policy.json").read_text())
    if callable(manifest):
        manifest(data)
        (folder / "macronav-policy.json").write_text(json.dumps(data))
    elif isinstance(manifest, str):
        (folder / "macronav-policy.json").write_text(manifest)
    graph = folder / data["onnx"]
    if onnx_bytes is not None:
        graph.write_bytes(onnx_bytes(graph.read_bytes()))
    if fifo:
        graph.unlink()
        os.mkfifo(graph)
    return folder


@pytest.mark.parametrize("change, fragment", [
    ({"manifest": "{"}, "macronav-policy.json: not valid JSON"),
    ({"manifest": "[1]"}, "not a JSON object"),
    ({"manifest": lambda d: d.update(onnx="../../etc/passwd")}, "'onnx' must name a file in this folder"),
    ({"manifest": lambda d: d.update(onnx="/etc/passwd")}, "'onnx' must name a file in this folder"),
    ({"manifest": lambda d: d.update(state_shape=[1, 1, 10**9])}, "'state_shape' must be"),
    ({"manifest": lambda d: d["inputs"][0].update(dtype="object")}, "'inputs' must be"),
    ({"manifest": lambda d: d.update(nav_config=None)}, "'nav_config' must be"),
    ({"onnx_bytes": lambda b: b[:1000]}, "onnxruntime cannot load it"),
    ({"onnx_bytes": lambda b: b""}, "onnxruntime cannot load it"),
    ({"fifo": True}, "not a regular file"),
])
def test_bad_exported_policy_folders_are_one_error_naming_the_file(exported_policy, tmp_path, change, fragment):
    """An exported folder from a stranger: bad JSON, a graph path that leaves the folder, a corrupt graph (was an
    onnxruntime traceback), a FIFO graph (was a hang)."""
    from macronav.deploy.runtime import OnnxDecider

    folder = _mutated_export(exported_policy, tmp_path, **change)
    with pytest.raises(ValueError, match=re.escape(fragment)) as err:
        OnnxDecider(folder)
    assert str(folder) in str(err.value)
    proc = run_cli(["eval", "--policy", f"onnx:{folder}", "--episodes", "procedural:1", "--workers", "1",
                    "--out", str(tmp_path / "ev")], tmp_path)
    assert_one_error_line(proc, fragment)


def test_an_intact_export_still_loads(exported_policy):
    from macronav.deploy.runtime import OnnxDecider

    decider = OnnxDecider(exported_policy)
    assert decider.manifest["format"] == "macronav-policy-onnx-v1" and decider.fields
