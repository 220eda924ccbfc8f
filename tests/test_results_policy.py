"""The results policy (results/README.md, "Policy"): every committed file of results/
meets it, except the files listed in results/migration.toml, which await migration and
can only leave that list.

Rules (each named; a violation's message names the file, the rule and what to do):

- `size`: a file over its kind's cap (`CAPS`).
- `window-series`: a fields.nc with (z, y) or z fields in windows outside its steady span
  (`analysis._common.steady_windows`): rewrite it with `python -m study.workflow.lean`.
- `not-lean`: a fields.nc with windows that is not in the lean form (no
  `lean_dropped_windows` attribute: the kinetic stress is still in it).
- `running-point`: a point without complete.json that holds more than its compact state
  (scene.toml, run_info.json, state.npz, state.json, sampler_state.npz, its provenance).
- `complete-sampler-state`: a complete point holding sampler_state.npz (only a running
  point needs the samplers' state to resume exactly; a complete one's rows are in
  timeseries.nc and its windows are closed).
- `unlinked-figure`: a PNG that no committed markdown file links.
- `png-timestamp`: a PNG with a tIME chunk or a dated text chunk (not byte-stable).
- `png-truecolour`: a PNG that is not an 8-bit palette (IHDR colour type 3): draw it with
  `analysis.reporting.figures_style.save_png`, which writes one (a third of the bytes).
- `absolute-path`: a provenance file (start_source.json, started_from.txt) recording an
  absolute path (record it relative to a tree: `runs:` or `results:`, study.rundir.StartRef).
- `absolute-path-text`: any other committed text file (.md, .toml, .json, .txt: reports,
  status, comparisons, tables, records) naming an absolute path of a machine (`/root/...`,
  `/work/...`): name it relative to a tree (`runs:SWEEP/POINT`, `results:SWEEP/...`). The
  hand-written notes (README.md: the campaign log) are not judged: they may name where a
  machine kept its runs, as history or as that machine's how-to.
- `symlink`: a symlink that is absolute or leads out of results/.
- `unknown-file`: a file in a point's directory that is none of the point's kinds.

results/migration.toml lists the files that break a rule today, each with its rule and
size: the test fails when a listed file meets the policy (remove its entry), grew, is
gone, or was not committed when the list was made (`LISTED_AT`: new files meet the policy
from the start)."""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
MIGRATION = "migration.toml"
#: the commit at which results/migration.toml was drawn up: a listed file must exist there
LISTED_AT = "074db20"

MB = 1_000_000
#: per kind (file name, or suffix for the rest): the largest committed size [bytes]
CAPS = {
    # a point (results/SWEEP/POINT/)
    "fields.nc": 6 * MB,          # averaged 1.1-2.3 MB; lean (5 steady windows of 100, W = 68) up to 3.9 MB
    "timeseries.nc": 1_500_000,   # largest 0.76 MB; +3 wall-force columns since session 32 (~1.0 MB)
    "state.npz": 1 * MB,          # compact state (largest 0.60 MB)
    "sampler_state.npz": 2 * MB,  # a running point's samplers' state (largest 1.36 MB)
    "summary.nc": 256_000,        # a sweep's scalars (largest 0.05 MB)
    ".png": 512_000,              # a linked figure (largest 0.45 MB)
    ".md": 256_000, ".toml": 256_000, ".json": 64_000, ".txt": 64_000,
}
#: any other file
DEFAULT_CAP = 64_000
#: a running point (no complete.json) commits its compact state and nothing else
COMPACT_STATE = {"scene.toml", "run_info.json", "state.npz", "state.json", "sampler_state.npz",
                 "start_source.json", "started_from.txt"}
#: every file a point may hold
POINT_FILES = COMPACT_STATE | {"complete.json", "fields.nc", "timeseries.nc"}
PROVENANCE = ("start_source.json", "started_from.txt")
#: committed text that the `absolute-path-text` rule reads (provenance files have their own)
TEXT_SUFFIXES = (".md", ".toml", ".json", ".txt")
#: hand-written notes, not judged by `absolute-path-text`
NOTES = ("README.md",)
#: an absolute path: a `/` opening a token (start of line, after a space, quote, bracket,
#: `=`, `<`, `,` or `;`; not after `:`, so no URL) with at least two segments
ABSOLUTE_PATH_RE = re.compile(r"(?:^|(?<=[\s`'\"(\[=<,;]))/[A-Za-z0-9._~-]+/[A-Za-z0-9._~=+/-]*")
#: directories whose files the policy does not judge yet (the live campaign)
EXEMPT: tuple[str, ...] = ()


def cap(path: Path) -> int:
    return CAPS.get(path.name, CAPS.get(path.suffix, DEFAULT_CAP))


def committed_files(results: Path) -> list[Path]:
    """The committed files of `results` (git ls-files in a checkout, those still in the
    work tree; every file of a tree that is not one, e.g. a test's tmp tree), symlinks
    included, sorted."""
    try:
        out = subprocess.run(["git", "-C", str(results), "ls-files", "-z", "--full-name", "."],
                             capture_output=True, check=True, timeout=60).stdout
        top = Path(subprocess.run(["git", "-C", str(results), "rev-parse", "--show-toplevel"],
                                  capture_output=True, text=True, check=True).stdout.strip())
        if top.resolve() == results.resolve().parent:
            # a file deleted in the work tree but not yet in a commit is not judged
            return sorted(top / p for p in out.decode().split("\0") if p and os.path.lexists(top / p))
    except (OSError, subprocess.CalledProcessError, subprocess.TimeoutExpired):
        pass
    found = []
    for top, dirs, names in os.walk(results):  # symlinked directories are listed, not entered
        found += [Path(top) / n for n in names]
        found += [Path(top) / d for d in dirs if (Path(top) / d).is_symlink()]
    return sorted(found)


def _is_point(d: Path) -> bool:
    return (d / "scene.toml").is_file() or (d / "run_info.json").is_file()


def _links(md: Path) -> set[Path]:
    """The PNGs a markdown file links (markdown links or <img src>), as real paths."""
    out = set()
    for m in re.finditer(r"\]\(\s*<?([^)\s>]+\.png)>?|src=\"([^\"]+\.png)\"", md.read_text(errors="replace")):
        target = m.group(1) or m.group(2)
        if "://" not in target:
            out.add(Path(os.path.realpath(md.parent / target)))
    return out


def _png_colour_type(path: Path) -> int | None:
    """The IHDR colour type of a PNG (3: palette; 2: RGB; 6: RGBA), None without an IHDR."""
    b = path.read_bytes()[:29]
    if len(b) < 29 or b[12:16] != b"IHDR":
        return None
    return b[25]


def _png_dated(path: Path) -> str | None:
    """The chunk that dates a PNG (tIME, or a text chunk keyed by a time or date), or None."""
    b = path.read_bytes()
    i = 8
    while i + 8 <= len(b):
        (n,), kind = struct.unpack(">I", b[i:i + 4]), b[i + 4:i + 8]
        if kind == b"tIME":
            return "tIME"
        if kind in (b"tEXt", b"iTXt", b"zTXt"):
            key = b[i + 8:i + 8 + n].split(b"\0")[0].decode("latin-1")
            if re.search(r"time|date", key, re.I):
                return f"{kind.decode()} {key!r}"
        i += 12 + n
    return None


def _window_series(path: Path) -> str | None:
    """Why a fields.nc holds fields beyond its steady span, or None when it does not."""
    import netCDF4
    import numpy as np
    import xarray as xr

    sys.path.insert(0, str(ROOT))
    from analysis._common import steady_windows

    with xr.open_dataset(path, engine="netcdf4") as ds:
        n = int(ds.sizes.get("window", 0))
        keep = set(steady_windows(ds)) if n else set()
    outside = [i for i in range(n) if i not in keep]
    if not outside:
        return None
    with netCDF4.Dataset(path) as nc:
        for name, v in nc.variables.items():
            if "window" in v.dimensions and ("z" in v.dimensions or "y" in v.dimensions):
                ax = v.dimensions.index("window")
                a = np.asarray(np.ma.filled(np.take(v[...], outside, axis=ax), np.nan), dtype=float)
                if np.isfinite(a).any():
                    return (f"{name} has data in window(s) {outside[0]}..{outside[-1]} outside the steady "
                            f"span ({len(outside)} of {n} windows)")
    return None


def _not_lean(path: Path) -> bool:
    """Whether a fields.nc with windows lacks the lean form's record (`study.workflow.lean`)."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        return len(nc.dimensions.get("window", ())) > 0 and "lean_dropped_windows" not in nc.ncattrs()


def _absolute(path: Path) -> str | None:
    text = path.read_text(errors="replace")
    if path.name == "start_source.json":
        import json
        try:
            rec = json.loads(text)
        except ValueError:
            return "unreadable JSON"
        bad = [f"{k} = {v}" for k, v in sorted(rec.items()) if isinstance(v, str) and v.startswith("/")]
        return "; ".join(bad) or None
    line = text.strip()
    return line if line.startswith("/") else None


def _absolute_in_text(path: Path) -> str | None:
    """The first absolute path a text file names ('line N: PATH', and how many more), or None."""
    hits = [(i, m.group(0)) for i, line in enumerate(path.read_text(errors="replace").splitlines(), 1)
            for m in ABSOLUTE_PATH_RE.finditer(line)]
    if not hits:
        return None
    (line, first), more = hits[0], len(hits) - 1
    return f"line {line}: {first}" + (f" (and {more} more)" if more else "")


def violations(results: Path) -> list[tuple[Path, str, str]]:
    """(file, rule, detail) of every committed file of `results` that breaks the policy,
    sorted by file."""
    results = Path(results)
    files = committed_files(results)
    out: list[tuple[Path, str, str]] = []
    linked: set[Path] = set()
    for md in [f for f in files if f.suffix == ".md" and f.is_file()] + sorted(
            p for p in results.parent.glob("*.md")) + sorted(results.parent.glob("docs/*.md")):
        linked |= _links(md)
    for f in files:
        rel = f.relative_to(results)
        if rel.parts[0] in EXEMPT:
            continue
        if f.is_symlink():
            target = os.readlink(f)
            real = Path(os.path.realpath(f))
            if os.path.isabs(target) or not real.is_relative_to(results.resolve()):
                out.append((f, "symlink", f"-> {target}: links must be relative and stay in results/"))
            continue
        size = f.stat().st_size
        if size > cap(f):
            kind = f.name if f.name in CAPS else f.suffix or "other"
            out.append((f, "size", f"{size:,} bytes ({size / MB:.2f} MB) > cap {cap(f):,} bytes for {kind} files"))
        point = f.parent if _is_point(f.parent) else None
        if point is not None:
            if f.name not in POINT_FILES:
                out.append((f, "unknown-file", f"a point holds {', '.join(sorted(POINT_FILES))}"))
            elif not (point / "complete.json").exists() and f.name not in COMPACT_STATE:
                out.append((f, "running-point", "a point without complete.json commits only its compact "
                                                f"state ({', '.join(sorted(COMPACT_STATE))})"))
            elif (point / "complete.json").exists() and f.name == "sampler_state.npz":
                out.append((f, "complete-sampler-state",
                            "a complete point commits no samplers' state (its rows are in timeseries.nc, "
                            "its windows are closed): delete it, or re-export the point"))
            if f.name == "fields.nc":
                why = _window_series(f)
                if why:
                    out.append((f, "window-series", why + "; rewrite it: python -m study.workflow.lean "
                                                          f"{rel.parent}"))
                if _not_lean(f):
                    out.append((f, "not-lean", "not in the lean form (no lean_dropped_windows attribute): "
                                               f"python -m study.workflow.lean {rel.parent}"))
            if f.name in PROVENANCE:
                why = _absolute(f)
                if why:
                    out.append((f, "absolute-path", f"records {why}"))
        if (f.suffix in TEXT_SUFFIXES and f.name not in PROVENANCE and f.name not in NOTES
                and size <= cap(f)):
            why = _absolute_in_text(f)
            if why:
                out.append((f, "absolute-path-text", f"names an absolute path, {why}: name it relative "
                                                     "to a tree (runs:SWEEP/POINT, results:SWEEP/...)"))
        if f.suffix == ".png":
            if Path(os.path.realpath(f)) not in linked:
                out.append((f, "unlinked-figure", "no committed markdown file links it: link it from its "
                                                  "report or do not commit it"))
            dated = _png_dated(f)
            if dated:
                out.append((f, "png-timestamp", f"{dated} chunk: draw it with metadata without dates"))
            kind = _png_colour_type(f)
            if kind is not None and kind != 3:
                out.append((f, "png-truecolour", f"IHDR colour type {kind}, not a palette: draw it with "
                                                 "analysis.reporting.figures_style.save_png"))
    return sorted(out, key=lambda v: (str(v[0]), v[1]))


def load_migration(results: Path) -> dict[tuple[str, str], int]:
    """(path relative to results/, rule) -> the size listed, of results/migration.toml."""
    p = results / MIGRATION
    if not p.is_file():
        return {}
    doc = tomllib.loads(p.read_text())
    return {(e["path"], e["rule"]): int(e["bytes"]) for e in doc.get("file", [])}


def check(results: Path, listed_at: str | None = None) -> list[str]:
    """The policy's failure messages for `results` (empty: it meets the policy)."""
    results = Path(results)
    todo = load_migration(results)
    msgs, seen = [], set()
    for f, rule, detail in violations(results):
        rel = f.relative_to(results).as_posix()
        key = (rel, rule)
        if key in todo:
            seen.add(key)
            size = f.lstat().st_size
            if size > todo[key]:
                msgs.append(f"results/{rel}: awaiting migration ({rule}) but grew from {todo[key]} to "
                            f"{size} bytes: a listed file may only shrink or leave the list")
            continue
        msgs.append(f"results/{rel}: breaks the results policy, rule '{rule}': {detail} "
                    "(results/README.md, Policy)")
    for (rel, rule), size in sorted(todo.items()):
        if (rel, rule) in seen:
            continue
        if not (results / rel).exists():
            msgs.append(f"results/{rel}: listed in {MIGRATION} ({rule}) but not committed: remove its entry")
        else:
            msgs.append(f"results/{rel}: listed in {MIGRATION} ({rule}) but meets that rule now: "
                        "remove its entry")
    if listed_at:
        for rel, rule in sorted(todo):
            done = subprocess.run(["git", "-C", str(results), "cat-file", "-e", f"{listed_at}:results/{rel}"],
                                  capture_output=True)
            if done.returncode != 0:
                msgs.append(f"results/{rel}: listed in {MIGRATION} ({rule}) but not in results/ at "
                            f"{listed_at}: a new file meets the policy, it is not listed")
    return msgs


def _have_commit(commit: str) -> bool:
    return subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{commit}^{{commit}}"],
                          capture_output=True).returncode == 0


# ---------------------------------------------------------------------------- tests

def test_committed_results_meet_the_policy_or_await_migration():
    if not (RESULTS / "README.md").is_file():
        pytest.skip("no committed results/ (an installed wheel's tests)")
    msgs = check(RESULTS, LISTED_AT if _have_commit(LISTED_AT) else None)
    assert not msgs, f"{len(msgs)} policy failures:\n" + "\n".join(msgs[:60])


def _point(d: Path, complete: bool = True) -> Path:
    d.mkdir(parents=True)
    (d / "scene.toml").write_text("[channel]\ntheta_deg = 16.0\n")
    (d / "run_info.json").write_text('{"step": 10}')
    if complete:
        (d / "complete.json").write_text('{"outcome": "steady"}')
    return d


def test_an_oversized_file_fails_naming_the_file_and_the_rule(tmp_path):
    results = tmp_path / "results"
    p = _point(results / "sweep" / "theta_deg=16")
    (p / "state.npz").write_bytes(b"\0" * (CAPS["state.npz"] + 1))
    (p / "timeseries.nc").write_bytes(b"\0" * 1000)
    msgs = check(results)
    assert msgs == ["results/sweep/theta_deg=16/state.npz: breaks the results policy, rule 'size': "
                    "1,000,001 bytes (1.00 MB) > cap 1,000,000 bytes for state.npz files "
                    "(results/README.md, Policy)"], msgs
    # listed for migration at its size: passes; grown past it: fails
    (results / MIGRATION).write_text('[[file]]\npath = "sweep/theta_deg=16/state.npz"\nrule = "size"\n'
                                     f"bytes = {CAPS['state.npz'] + 1}\n")
    assert check(results) == []
    (p / "state.npz").write_bytes(b"\0" * (CAPS["state.npz"] + 2))
    assert "grew from" in check(results)[0]
    # migrated (back under its cap) but still listed: the entry must go
    (p / "state.npz").write_bytes(b"\0" * 10)
    assert check(results) == ["results/sweep/theta_deg=16/state.npz: listed in migration.toml (size) "
                              "but meets that rule now: remove its entry"]


def test_window_series_running_points_figures_and_provenance(tmp_path):
    import numpy as np
    import xarray as xr

    results = tmp_path / "results"
    p = _point(results / "sweep" / "theta_deg=16")
    n, nz, ny = 4, 3, 2
    start = np.arange(n) * 100.0
    ds = xr.Dataset(
        {"packing_fraction": (("window", "z", "y"), np.full((n, nz, ny), 0.5, dtype="float32")),
         "kinetic_stress_xx": (("window", "z", "y"), np.full((n, nz, ny), 0.1, dtype="float32")),
         "kinetic_energy": ("window", np.ones(n)), "n_samples": ("window", np.full(n, 10, dtype="int32"))},
        coords={"window": np.arange(n, dtype="int32"), "window_start": ("window", start),
                "window_end": ("window", start + 100), "z": np.arange(nz, dtype=float),
                "y": np.arange(ny, dtype=float)},
        attrs={"steady_since": 200.0, "outcome": "steady"})
    ds.to_netcdf(p / "fields.nc", encoding={k: {"_FillValue": np.float32("nan"), "zlib": True}
                                            for k in ("packing_fraction", "kinetic_stress_xx")})
    run = _point(results / "sweep" / "theta_deg=17", complete=False)
    (run / "timeseries.nc").write_bytes(b"x")
    (run / "sampler_state.npz").write_bytes(b"x")  # a running point's: allowed
    (p / "sampler_state.npz").write_bytes(b"x")    # a complete point's: not
    (run / "start_source.json").write_text('{"directory": "/root/chute-runs/sweep/theta_deg=16", "time": 5}')
    (results / "sweep" / "figures").mkdir()
    (results / "sweep" / "figures" / "a.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    (results / "sweep" / "figures" / "b.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    from PIL import Image

    Image.new("RGB", (4, 4), (200, 10, 10)).save(results / "sweep" / "figures" / "c.png")  # truecolour
    Image.new("RGB", (4, 4), (200, 10, 10)).quantize(8).save(results / "sweep" / "figures" / "d.png")
    (results / "sweep" / "report.md").write_text("![a](figures/a.png)\n![c](figures/c.png) ![d](figures/d.png)\n")
    (results / "link").symlink_to(tmp_path)
    rules = {(f.relative_to(results).as_posix(), r) for f, r, _ in violations(results)}
    assert rules == {("sweep/theta_deg=16/fields.nc", "window-series"), ("sweep/theta_deg=16/fields.nc", "not-lean"),
                     ("sweep/theta_deg=17/timeseries.nc", "running-point"),
                     ("sweep/theta_deg=16/sampler_state.npz", "complete-sampler-state"),
                     ("sweep/theta_deg=17/start_source.json", "absolute-path"),
                     ("sweep/figures/b.png", "unlinked-figure"), ("sweep/figures/c.png", "png-truecolour"),
                     ("link", "symlink")}, rules
    # the lean tool's form meets the window rule: windows 0-1 (before steady_since) dropped
    sys.path.insert(0, str(ROOT))
    from study.workflow.lean import make_lean
    (tmp_path / "copy.nc").write_bytes((p / "fields.nc").read_bytes())
    assert make_lean(p).dropped_windows == (0, 1)
    assert make_lean(tmp_path / "copy.nc").action == "rewritten"
    assert (tmp_path / "copy.nc").read_bytes() == (p / "fields.nc").read_bytes()  # deterministic
    assert make_lean(p).action == "already lean"
    with xr.open_dataset(p / "fields.nc") as lean, xr.open_dataset(tmp_path / "copy.nc") as again:
        assert np.isnan(lean.packing_fraction.isel(window=[0, 1])).all()
        assert (lean.packing_fraction.isel(window=[2, 3]) == 0.5).all()
        assert np.isnan(lean.kinetic_stress_xx).all()  # read by no report: dropped everywhere
        assert (lean.kinetic_energy == 1).all() and lean.attrs["lean_dropped_windows"] == "0-1"
        assert lean.attrs["steady_since"] == 200.0 and lean.attrs["outcome"] == "steady"
    left = {(f.relative_to(results).as_posix(), r) for f, r, _ in violations(results)}
    assert not left & {("sweep/theta_deg=16/fields.nc", "window-series"), ("sweep/theta_deg=16/fields.nc", "not-lean")}


def test_text_naming_an_absolute_path_fails_and_a_tree_reference_passes(tmp_path):
    """`absolute-path-text`: a report's provenance line or a status header naming the
    machine's directory fails, naming the file, the line and the path; the same text
    relative to a tree passes, and so do a URL, units (sqrt(D/g), m g/D^2) and a
    hand-written README.md naming a machine's directory."""
    results = tmp_path / "results"
    sweep = results / "sweep"
    _point(sweep / "theta_deg=16")
    (sweep / "status.md").write_text("# Status of the sweep exported from `/root/chute-runs/sweep`\n")
    (sweep / "report.md").write_text(
        "KE [m g D] over sqrt(D/g), stress [m g/D^2]; doi https://doi.org/10.1103/PhysRevE.87.022202\n"
        "- started from: `/work/main/results/sweep/theta_deg=16/state.npz`\n"
        "Reference: `/root/chute-runs/sweep/theta_deg=16` (started from /root/chute-runs/a/b)\n")
    (sweep / "README.md").write_text("The campaign ran in `/root/chute-runs` (that machine's $RUNS).\n")
    (sweep / "theta_deg=16" / "run_info.json").write_text('{"step": 10, "log": "/tmp/x/log.lammps"}')
    found = {(f.relative_to(results).as_posix(), r, d) for f, r, d in violations(results)}
    assert {(f, r) for f, r, _ in found} == {("sweep/status.md", "absolute-path-text"),
                                             ("sweep/report.md", "absolute-path-text"),
                                             ("sweep/theta_deg=16/run_info.json", "absolute-path-text")}, found
    detail = {f: d for f, _, d in found}
    assert "line 1: /root/chute-runs/sweep" in detail["sweep/status.md"]
    assert "line 2: /work/main/results/sweep/theta_deg=16/state.npz (and 2 more)" in detail["sweep/report.md"]
    assert check(results) and all("rule 'absolute-path-text'" in m for m in check(results))
    # relative to a tree: passes
    (sweep / "status.md").write_text("# Status of the sweep exported from `runs:sweep`\n")
    (sweep / "report.md").write_text("- started from: `results:sweep/theta_deg=16/state.npz`\n"
                                     "Reference: `runs:sweep/theta_deg=16` (started from runs:a/b)\n")
    (sweep / "theta_deg=16" / "run_info.json").write_text('{"step": 10}')
    assert check(results) == []


#: why each rule's files still break it (migration.toml's section comments)
MIGRATION_NOTES = {
    "window-series": "fields.nc with fields outside the steady span: python -m study.workflow.lean "
                     "DIR (next batches)",
    "not-lean": "fields.nc not yet in the lean form (kinetic stress still in it): python -m "
                "study.workflow.lean DIR",
    "size": "over the cap of its kind: a whole window series (lean, each is under 6 MB)",
    "running-point": "a running point's fields and series: delete them (the analysis reads a "
                     "running point from its compact state: analysis.summary.compact_timeseries)",
    "absolute-path": "provenance recorded as an absolute path of the machine that ran it; report.md "
                     "prints start_source.json's directory, so rewriting it changes the report",
    "unlinked-figure": "a figure that no markdown links: link it from its comparison or drop it",
    "absolute-path-text": "text naming an absolute path of the machine that wrote it: rewrite it "
                          "relative to a tree (runs:SWEEP/POINT, results:SWEEP/...)",
}


def migration_toml(results: Path) -> str:
    """results/migration.toml for what breaks the policy in `results` now."""
    by_rule: dict[str, list[Path]] = {}
    for f, rule, _ in violations(results):
        by_rule.setdefault(rule, []).append(f)
    out = ["# Files of results/ that do not meet the results policy yet (results/README.md, Policy),",
           "# each with the rule it breaks and its size today [bytes]. tests/test_results_policy.py",
           "# passes while every other file meets the policy; it fails when a file listed here grew,",
           "# meets its rule (remove its entry), is gone, or was not in results/ at the commit the",
           "# list was drawn up from (LISTED_AT): the list can only shrink. After a migration batch:",
           "# python tests/test_results_policy.py > results/migration.toml", ""]
    order = [r for r in MIGRATION_NOTES if r in by_rule] + sorted(set(by_rule) - set(MIGRATION_NOTES))
    for rule in order:
        items = by_rule[rule]
        size = sum(f.lstat().st_size for f in items)
        out += [f"# --- {rule}: {len(items)} files, {size / MB:.1f} MB. {MIGRATION_NOTES.get(rule, '')}", ""]
        for f in items:
            out += ["[[file]]", f'path = "{f.relative_to(results).as_posix()}"', f'rule = "{rule}"',
                    f"bytes = {f.lstat().st_size}", ""]
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    # python tests/test_results_policy.py > results/migration.toml: what awaits migration now
    sys.stdout.write(migration_toml(RESULTS))
