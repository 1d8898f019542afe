"""The repository holds sources, documentation, small data and the shipped checkpoints, no generated artefacts."""

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MAX_FILE = 5 * 2**20  # bytes, for every tracked file but the shipped checkpoints
# bytes, the shipped checkpoints together: a handful of ~1-2 MiB policies and encoders, and Table III's six 0.6 MiB
# task-subset encoders (each 1-2 h of pre-training, kept so that a lost runs/ folder does not cost it again)
MAX_CHECKPOINTS = 14 * 2**20
MAX_REST = 7 * 2**20  # bytes, everything else tracked: sources, docs and compact results


def tracked_files():
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, check=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        pytest.skip("not a git checkout")
    return [ROOT / p for p in out.stdout.decode().split("\0") if p]


def shipped_checkpoint(path: Path) -> bool:
    if path.parent.parent == ROOT / "results" / "learning" and path.parent.name.startswith("ssl-sub-"):
        return path.name == "encoder.pt"  # a Table III encoder (benchmarks/learning/table3.sh)
    return path.parent == ROOT / "checkpoints" and path.suffix == ".pt"


def test_no_tracked_file_is_large_except_the_shipped_checkpoints():
    files = [p for p in tracked_files() if p.is_file()]
    large = [str(p.relative_to(ROOT)) for p in files if p.stat().st_size > MAX_FILE and not shipped_checkpoint(p)]
    assert large == []
    checkpoints = sum(p.stat().st_size for p in files if shipped_checkpoint(p))
    rest = sum(p.stat().st_size for p in files if not shipped_checkpoint(p))
    assert checkpoints < MAX_CHECKPOINTS, f"{checkpoints / 2**20:.1f} MiB of shipped checkpoints"
    assert rest < MAX_REST, f"{rest / 2**20:.1f} MiB tracked besides the shipped checkpoints"


def test_no_generated_artefacts_are_tracked():
    generated = []
    for p in tracked_files():
        rel = p.relative_to(ROOT)
        if (
            rel.parts[0] in ("runs", "out", "build")
            or p.name.startswith("events.out.tfevents")
            or (p.name.startswith("replay") and p.suffix == ".npz")
            or p.name in ("last.pt", "episodes.csv")
            or p.suffix == ".log"
        ):
            generated.append(str(rel))
    assert generated == []


def test_gitignore_covers_the_generated_artefacts():
    names = ["runs/x/last.pt", "results/r/replay.npz", "results/r/tb/events.out.tfevents.1.host.2.0",
             "results/r/eval/e/episodes.csv", "results/r/eval/e/trajectories/0000.png", "out/eval/x/summary.json",
             "results/r.log"]
    out = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index", *names], capture_output=True, text=True)
    assert sorted(out.stdout.split()) == sorted(names)


@pytest.mark.parametrize("folder, pattern", [("cpp", "src/*.cpp"), ("cpp", "src/*.hpp"), ("cpp", "include/macronav/*.hpp"),
                                             ("bindings", "*.cpp"), ("tests/cpp", "test_*.cpp"), ("cpp/bench", "*.cpp")])
def test_cmake_lists_every_source(folder, pattern):
    """Sources are listed by hand (no file(GLOB)): a new file must be added to its CMakeLists.txt."""
    listed = (ROOT / folder / "CMakeLists.txt").read_text()
    missing = [p.name for p in sorted((ROOT / folder).glob(pattern))
               if p.relative_to(ROOT / folder).as_posix() not in listed and p.name not in listed.split()]
    assert missing == []


DOCS = ["README.md", "checkpoints/README.md", "results/README.md", "benchmarks/results/README.md", "docs/method.md",
        "docs/learning.md", "docs/training.md"]


@pytest.mark.parametrize("doc", DOCS)
def test_files_the_docs_cite_are_in_the_repository(doc):
    """Markdown links and `results/...`, `checkpoints/...` paths in the docs name files a fresh clone has."""
    import re

    path = ROOT / doc
    text = path.read_text()
    cited = {m for m in re.findall(r"\]\(([^)#\s]+)[^)]*\)", text) if "://" not in m}
    missing = [m for m in sorted(cited) if not (path.parent / m).exists()]
    for m in re.findall(r"`((?:results|checkpoints)/[^`\s]+)`", text):
        if not any(ch in m for ch in "*{}") and "NAME" not in m and "LIST" not in m and not (ROOT / m).exists():
            missing.append(m)
    assert missing == []
