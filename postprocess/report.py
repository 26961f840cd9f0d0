"""``results/report.html``: one page with the campaign's results, and the step that makes everything it shows.

:func:`build_results` runs after :func:`postprocess.pipeline.process_campaign`: the friction law
(:mod:`postprocess.law.campaign_law`), the paper's figures (:mod:`postprocess.figures.paper`), per run
the ParaView series, the Parquet h(x, t) and the 3D snapshots (:mod:`postprocess.paraview`,
:mod:`postprocess.snapshots`; the snapshots can be skipped), then the page (:func:`report_html`):

1. summary; 2. the friction law (table, the levels tried, the noise model); 3. DEM against the paper
(:mod:`postprocess.comparison`); the tribometer's runs, where the campaign has any
(:mod:`postprocess.tribometer_report`: its mu(H) with Eq. (9), the droplet's mu_eff beside it); 4. the runs with
their flags, then their inner state (K, R, slip and shear, the friction loop, the closure, each run's figure:
:mod:`postprocess.inner_report`); 5. the points (replicates combined:
``results/points.csv`` when the pipeline wrote it, else combined here from runs.csv and the
manifest); 6. the figures; 7. the 3D snapshots and the ParaView series; 8. the core-hours spent;
9. provenance. Images are linked relatively (``figures/fig2c.png``), so the folder can be moved or
copied whole; a script marks each image as loaded or not (for the browser test).
"""
from __future__ import annotations

import hashlib
import html
import json
import math
import platform
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from campaign import atomic
from campaign.errors import LayoutError
from campaign.layout import CampaignLayout
from campaign.planning.parameters import PARAMETERS
from campaign.record import RunRecord
from campaign.running.recovery import read_state
from postprocess.calibration_section import calibration_section, read_summary
from postprocess.figures.paper import CAPTIONS, FIGURES, draw_figures
from postprocess.comparison import compare
from postprocess.inner_report import inner_section
from postprocess.law.campaign_law import campaign_law, law_rows, write_law
from postprocess.paraview import write_profiles_parquet, write_pvd_series
from postprocess.pipeline import FAILURE_FLAGS, read_run_record
from postprocess.spreading import USABLE_FLAGS
from postprocess.tribometer_report import droplet_rows, tribometer_section, write_tribometer_figure

Progress = Callable[[str], None]
LIBRARIES = ("numpy", "scipy", "pandas", "matplotlib", "polars", "meshio", "pyvista")
POINT_SKIP = {"run_id", "seed"}


@dataclass
class RunArtifacts:
    """What was made for one run: its .pvd, Parquet and snapshots (paths relative to results/)."""

    run_id: str
    pvd: str = ""
    parquet: str = ""
    snapshots: list[str] = field(default_factory=list)
    note: str = ""


def _relative(path: Path, layout: CampaignLayout) -> str:
    return path.relative_to(layout.results_dir).as_posix()


#: flags of a run whose files could not be read or measured: nothing is made from them (the row's reason says why)
UNREADABLE_FLAGS = FAILURE_FLAGS


def run_artifacts(layout: CampaignLayout, run_id: str, snapshots: bool, flag: str = "") -> RunArtifacts:
    """The ParaView series, the Parquet profiles and (optionally) the snapshots of one run.

    A run whose dumps or run.json could not be read (``flag`` in :data:`UNREADABLE_FLAGS`, or a run.json that
    is damaged now) gets a note instead, and the other runs go on.
    """
    paths, results = layout.run(run_id), layout.results_for_run(run_id)
    made = RunArtifacts(run_id)
    if flag in UNREADABLE_FLAGS:
        made.note = f"not made: the run is flagged {flag} in runs.csv"
        return made
    try:
        record = read_run_record(paths)
    except LayoutError as exc:
        made.note = f"not made: {exc}"
        return made
    parquet = write_profiles_parquet(results)
    if parquet is not None:
        made.parquet = _relative(parquet, layout)
    if not paths.dump_files():
        kept = results.pvd(run_id)
        made.pvd = _relative(kept, layout) if kept.is_file() else ""
        made.note = ("its dumps are gone: the ParaView series is the one made from them before" if made.pvd else
                     "no dumps")
        return made
    si, derived = record.parameters, record.derived
    frames = write_pvd_series(paths, results, float(derived["timestep_s"]), int(derived["shake_start_step"]))
    made.pvd = _relative(results.pvd(run_id), layout)
    if snapshots and frames:
        from postprocess.snapshots import render_snapshots  # pyvista loads VTK: only when asked for

        pictures = render_snapshots(frames, results, si.tray_length_m, si.slice_width_m, si.grain_diameter_m, run_id)
        made.snapshots = [_relative(p, layout) for p in pictures]
    elif not snapshots:
        made.note = "3D snapshots skipped (--no-3d)"
    return made


def points_table(layout: CampaignLayout, table: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """Replicates combined per point: results/points.csv if the pipeline wrote it, else combined here."""
    if layout.points_table.is_file():
        return pd.read_csv(layout.points_table), f"{layout.points_table.name} (written by postprocess)"
    manifest = pd.DataFrame(layout.read_manifest())
    manifest = manifest.apply(_numeric_if_possible)
    keys = [p.si_name for p in PARAMETERS if p.si_name in manifest.columns and p.si_name not in POINT_SKIP]
    varying = [c for c in keys if manifest[c].nunique() > 1]
    merged = table.merge(manifest[["run_id", *keys]].rename(columns={c: f"{c}__plan" for c in keys}), on="run_id")
    group = [f"{c}__plan" for c in keys]
    rows = []
    for _, runs in merged.groupby(group, sort=False, dropna=False):
        ok = runs[runs["flag"].isin(USABLE_FLAGS)]["mu_eff"]
        row = {c: runs[f"{c}__plan"].iloc[0] for c in varying}
        row.update(n=int(len(runs)), n_ok=int(len(ok)), mu_eff_mean=float(ok.mean()) if len(ok) else math.nan,
                   mu_eff_sd=float(ok.std(ddof=1)) if len(ok) > 1 else math.nan)
        rows.append(row)
    return pd.DataFrame(rows), "combined here from runs.csv (results/points.csv not written by this postprocess)"


def _numeric_if_possible(column: pd.Series) -> pd.Series:
    if column.name == "run_id":
        return column
    try:
        return pd.to_numeric(column)
    except (ValueError, TypeError):
        return column


def core_hours(layout: CampaignLayout) -> tuple[float, float, float, int]:
    """Core-hours, CPU-hours and wall-hours spent by the campaign's runs (state.json), and how many runs count.

    Core-hours are wall time x MPI ranks (``core_s``: what a cluster bills for the cores it gives a run);
    CPU-hours are the user + system time LIGGGHTS and its ranks used (``cpu_s``), which a loaded machine does
    not inflate. A run recorded before ``cpu_s`` existed adds to the core-hours only.
    """
    core = cpu = wall = 0.0
    counted = 0
    for run_id in layout.run_ids():
        state = read_state(layout.run(run_id))
        if state.core_s is not None:
            core += float(state.core_s)
            cpu += float(state.cpu_s or 0.0)
            wall += float(state.wall_s or 0.0)
            counted += 1
    return core / 3600.0, cpu / 3600.0, wall / 3600.0, counted


def provenance(layout: CampaignLayout, first: RunRecord | None) -> dict[str, str]:
    """Where the numbers come from: versions of the tool, LIGGGHTS, templates, libraries; hashes (``first``: the
    first run.json of the plan that can be read, :func:`_first_run_record`)."""
    out: dict[str, str] = {}
    try:
        plan = json.loads(layout.plan.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # no plan.json, or a damaged one: its lines are left out
        plan = {}
    if isinstance(plan, dict) and plan:
        out.update({"campaign version": str(plan.get("package_version")), "spec sha256": str(plan.get("spec_sha256"))})
    if first is not None and first.provenance:
        out.update({"LIGGGHTS": str(first.provenance.get("liggghts_version")),
                    "deck templates sha256": str(first.provenance.get("template_sha256"))})
    from postprocess.pipeline import ANALYSIS_VERSION

    out["analysis version"] = str(ANALYSIS_VERSION)
    out["python"] = platform.python_version()
    for name in LIBRARIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    out["host"] = platform.node()
    return out


#: Bump when the report or what it holds changes, so that it is made again.
REPORT_VERSION = 5


def report_inputs(layout: CampaignLayout, snapshots: bool) -> str:
    """What the report is made from, by content: runs.csv, points.csv, the spec and the manifest, each run's
    summary.json (which holds the fingerprint of the dumps its row was measured from and the analysis version),
    state.json (the core-hours) and inner-state figure (the page links it), whether its dumps are there, and the
    options and versions."""
    from postprocess.pipeline import ANALYSIS_VERSION

    digest = hashlib.sha256(f"{snapshots}:{REPORT_VERSION}:{ANALYSIS_VERSION}".encode())
    named = [layout.results_table, layout.points_table, layout.spec, layout.manifest]
    run_ids = list(dict.fromkeys([*layout.run_ids(), *_table_run_ids(layout)]))
    for run_id in run_ids:
        paths = layout.run(run_id)
        results = layout.results_for_run(run_id)
        named += [results.summary, paths.state, results.inner_figure.with_suffix(".png")]
        digest.update(f"{run_id}:dumps:{bool(paths.dump_files())}".encode())
    if layout.calibration.summary.is_file():  # a calibration's section (campaign calibrate)
        named.append(layout.calibration.summary)
    for path in named:
        digest.update(str(path.relative_to(layout.root)).encode())
        digest.update(_sha256(path).encode())
    return digest.hexdigest()


def _table_run_ids(layout: CampaignLayout) -> list[str]:
    try:
        return [str(r) for r in pd.read_csv(layout.results_table, usecols=["run_id"])["run_id"]]
    except (OSError, ValueError):
        return []


def _sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, or "absent"."""
    try:
        with path.open("rb") as handle:
            return hashlib.file_digest(handle, "sha256").hexdigest()
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
        return "absent"


def report_outputs(layout: CampaignLayout) -> dict[str, str]:
    """Every file a report build writes under results/, relative path -> SHA-256 of its bytes: the page, the law,
    the figures, and per run the Parquet profiles, the ParaView series and the snapshots."""
    paths = [layout.report, layout.friction_law, layout.law_windows, *sorted(layout.figures_dir.glob("*.png")),
             *sorted(layout.figures_dir.glob("*.svg"))]
    for run_id in _table_run_ids(layout):
        results = layout.results_for_run(run_id)
        paths += [results.profiles_parquet, results.pvd(run_id), *sorted(results.snapshots.glob("*.png")),
                  *sorted(results.paraview.glob("*.vtu"))]
    return {_relative(p, layout): _sha256(p) for p in paths if p.is_file() and not p.name.startswith(".")}


def _stale(layout: CampaignLayout, inputs: str) -> str | None:
    """Why the report must be made again (None when its inputs and every file it made are as recorded)."""
    try:
        stamp = json.loads(layout.report_fingerprint.read_text(encoding="utf-8"))
        recorded, outputs = stamp["inputs"], dict(stamp["outputs"])
    except (OSError, ValueError, KeyError, TypeError):
        return "no record of the last report"
    if recorded != inputs:
        return "the runs, their results or the options changed"
    for name, digest in outputs.items():
        if _sha256(layout.results_dir / name) != digest:
            return f"results/{name} is not the file the last report made (missing, cut short or changed)"
    return None if layout.report.is_file() else "report.html is missing"


def build_results(directory: Path, *, snapshots: bool = True, progress: Progress | None = None,
                  force: bool = False) -> Path:
    """Everything after runs.csv: the law, the figures, per-run series and snapshots, and report.html.

    Nothing is made again when what the report is made from (:func:`report_inputs`: runs.csv, each run's
    summary and state, the options, by content) is as recorded for the last report and every file that report
    made holds the bytes it made (:func:`report_outputs`; the record, ``.report.fingerprint``, is written
    last), unless ``force``.
    """
    layout = CampaignLayout(Path(directory))
    say = progress or (lambda message: None)
    inputs = report_inputs(layout, snapshots)
    why = "--force" if force else _stale(layout, inputs)
    if why is None:
        say(f"{layout.report} is up to date (runs, results and options unchanged; every file it made as it made it)")
        return layout.report
    say(f"making the report: {why}")
    table = pd.read_csv(layout.results_table)
    droplet = droplet_rows(table)  # the tribometer's runs have no spreading: their own section below
    result = campaign_law(layout, droplet)
    document = write_law(layout, result)
    say(f"wrote {layout.friction_law} (level: {document['level']})")
    figures = draw_figures(layout, droplet, result)
    tribometer_figure = write_tribometer_figure(layout.figures_dir, table)
    say(f"wrote {len(figures)} figures to {layout.figures_dir}")
    artifacts = []
    for run_id, flag in zip(table["run_id"], table["flag"]):
        artifacts.append(run_artifacts(layout, str(run_id), snapshots, str(flag)))
        say(f"{run_id}: ParaView series{' and 3D snapshots' if snapshots else ''} written")
    points, points_source = points_table(layout, table)
    spec = layout.spec.read_text(encoding="utf-8") if layout.spec.is_file() else ""
    first = _first_run_record(layout)
    contact = first.parameters.tray_friction if first is not None else None
    page = report_html(layout, table, document, compare(droplet, document, contact), points, points_source,
                       {k: [_relative(p, layout) for p in v] for k, v in figures.items()}, artifacts,
                       core_hours(layout), provenance(layout, first), spec,
                       tribometer=tribometer_section(table, [_relative(p, layout) for p in tribometer_figure]))
    atomic.write_text(layout.report, page)
    atomic.write_json(layout.report_fingerprint, {"inputs": inputs, "outputs": report_outputs(layout)})
    return layout.report


def _first_run_record(layout: CampaignLayout) -> RunRecord | None:
    """The first run.json of the plan that can be read (a damaged one is passed over), or None."""
    for run_id in layout.run_ids():
        try:
            return RunRecord.read(layout.run(run_id))
        except LayoutError:
            continue
    return None


# ---------------------------------------------------------------- the page

def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _number(value: Any, digits: int = 4) -> str:
    if isinstance(value, (float, np.floating)):
        return "–" if not math.isfinite(value) else f"{value:.{digits}g}"
    return _e(value)


def _table(columns: list[str], rows: list[list[str]], css: list[str] | None = None) -> str:
    head = "".join(f"<th>{_e(c)}</th>" for c in columns)
    body = "".join(f"<tr class=\"{(css or [''] * len(rows))[i]}\">" + "".join(f"<td>{cell}</td>" for cell in row)
                   + "</tr>" for i, row in enumerate(rows))
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _runs_section(table: pd.DataFrame) -> str:
    columns = ["run", "a (mm)", "f (Hz)", "S (mm²)", "Γ (–)", "I (–)", "μ_eff (–)", "H start → end (d)", "flag",
               "reason"]
    rows, css = [], []
    for _, r in table.iterrows():
        d = float(r.get("grain_diameter_m", math.nan))
        h0, h1 = (float(r.get(k, math.nan)) / d for k in ("height_start_m", "height_end_m"))
        mu = "–" if not math.isfinite(float(r["mu_eff"])) else f"{r['mu_eff']:.4g} ± {r['mu_eff_stderr']:.2g}"
        rows.append([_e(r["run_id"]), _number(r["amplitude_m"] * 1e3), _number(r["frequency_hz"]),
                     _number(r["section_m2"] * 1e6), _number(r["gamma"]), _number(r["inertial_number"]), _e(mu),
                     f"{_number(h0, 3)} → {_number(h1, 3)}",
                     f"<b>{_e(r['flag'])}</b>{' (dumps gone)' if _is_true(r.get('dumps_gone')) else ''}",
                     _e(r["reason"])])
        css.append("ok" if r["flag"] in USABLE_FLAGS else "flagged")
    return _table(columns, rows, css)


def _is_true(value: Any) -> bool:
    """A runs.csv boolean as pandas reads it (True, or the text "True"), False for NaN and anything else."""
    return value is True or (isinstance(value, (bool, np.bool_)) and bool(value)) or str(value) == "True"


def _points_section(points: pd.DataFrame, source: str) -> str:
    columns = list(points.columns)
    rows = [[_number(v) for v in row] for row in points.itertuples(index=False)]
    return f"<p class=\"note\">Source: {_e(source)}.</p>" + _table(columns, rows)


def _law_section(document: dict[str, Any]) -> str:
    rows = [[_e(r["parameter"]), _e(r["value"]), _e(r["paper"]), _e(_short(r["note"]))] for r in law_rows(document)]
    attempts = "".join(f"<li><b>{_e(a['level'])}</b>: {'accepted' if a['accepted'] else 'rejected'} — "
                       f"{_e(a['reason'])}</li>" for a in document["attempts"])
    noise = {k: (math.nan if v is None else v) for k, v in document.get("noise", {}).items()}
    noise_text = (f"Frames' width noise: lag-1 correlation {noise.get('frame_correlation', math.nan):.3g}"
                  f"{' (at its bound)' if noise.get('frame_correlation_at_bound') else ''}; overall scale "
                  f"{noise.get('scale', math.nan):.3g} (within runs {noise.get('within_scale', math.nan):.3g}); "
                  f"run-to-run offset {noise.get('run_scatter', math.nan):.2g}, "
                  f"{noise.get('run_scatter_basis', 'source not recorded')}"
                  f"; {noise.get('n_windows', 0)} independent windows of {noise.get('n_runs', 0)} runs.")
    excluded = "".join(f"<li>{_e(k)}: {_e(v)}</li>" for k, v in document.get("excluded_runs", {}).items())
    return (f"<p>{_e(document['law'])}. Accepted level: <b>{_e(document['level'])}</b> — "
            f"{_e(document['level_meaning'])}.</p>"
            + _table(["parameter", "this campaign", "paper", "note"], rows)
            + f"<p>{_e(document['trend']['verdict'])}. μ_P(I): {_e(document['mu_p'].get('verdict', ''))}</p>"
            + f"<h3>Levels tried</h3><ul>{attempts}</ul><p class=\"note\">{_e(noise_text)}</p>"
            + (f"<h3>Runs left out of the law</h3><ul>{excluded}</ul>" if excluded else "")
            + "<p class=\"note\">Files: <a href=\"friction_law.json\">friction_law.json</a>, "
              "<a href=\"law_windows.csv\">law_windows.csv</a>.</p>")


def _short(text: str, limit: int = 220) -> str:
    return text if len(text) <= limit else text[:limit].rsplit(" ", 1)[0] + " … (see friction_law.json)"


def _comparison_section(findings) -> str:
    rows = [[_e(f.topic), _e(f.paper), _e(f.dem), f"<span class=\"{f.verdict.replace(' ', '-')}\">{_e(f.verdict)}"
             f"</span>", _e(f.why)] for f in findings]
    agree = sum(f.verdict == "agrees" for f in findings)
    disagree = sum(f.verdict == "disagrees" for f in findings)
    return (f"<p>Of {len(findings)} findings of the paper, this campaign agrees with {agree}, disagrees with "
            f"{disagree}, and cannot tell {len(findings) - agree - disagree}.</p>"
            + _table(["finding", "paper", "this DEM campaign", "verdict", "why"], rows))


def _figures_section(figures: dict[str, list[str]]) -> str:
    parts = []
    for name in FIGURES:
        png, svg = figures[name]
        parts.append(f"<figure id=\"{name}\"><img src=\"{_e(png)}\" alt=\"{_e(name)}\">"
                     f"<figcaption>{_e(CAPTIONS[name])} <a href=\"{_e(svg)}\">SVG</a></figcaption></figure>")
    return "".join(parts)


def _snapshots_section(artifacts: list[RunArtifacts]) -> str:
    parts = []
    for made in artifacts:
        links = " ".join(x for x in (f"<a href=\"{_e(made.pvd)}\">ParaView series (.pvd)</a>" if made.pvd else "",
                                     f"<a href=\"{_e(made.parquet)}\">h(x, t) Parquet</a>" if made.parquet else "")
                         if x)
        images = "".join(f"<img class=\"snapshot\" src=\"{_e(p)}\" alt=\"{_e(made.run_id)} {_e(Path(p).stem)}\">"
                         for p in made.snapshots)
        parts.append(f"<h3>{_e(made.run_id)}</h3><p>{links} {_e(made.note)}</p>{images}")
    return "".join(parts)


STYLE = """body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0;font-size:0.85em}td,th{border:1px solid #ccc;padding:3px 6px}
th{background:#eee}tr.flagged{background:#fde2e2}.note{color:#555;font-size:0.85em}
.agrees{color:#075;font-weight:bold}.disagrees{color:#b00;font-weight:bold}.cannot-tell{color:#777}
figure{margin:1em 0}figure img{max-width:780px;width:100%}img.snapshot{max-width:100%;display:block;margin:0.3em 0}
pre{background:#f6f6f6;padding:0.5em;font-size:0.8em;overflow:auto}"""
CHECK_IMAGES = """<script>
window.addEventListener("load", function () {
  for (const img of document.images) { img.dataset.loaded = (img.complete && img.naturalWidth > 0) ? "yes" : "no"; }
  document.body.dataset.imagesChecked = String(document.images.length);
});
</script>"""


def report_html(layout: CampaignLayout, table: pd.DataFrame, document: dict[str, Any], findings, points: pd.DataFrame,
                points_source: str, figures: dict[str, list[str]], artifacts: list[RunArtifacts],
                hours: tuple[float, float, float, int], prov: dict[str, str], spec: str, tribometer: str = "") -> str:
    """The page (see the module docstring); ``tribometer``: the tribometer's section, when the campaign ran it."""
    n_ok = int(table["flag"].isin(USABLE_FLAGS).sum())
    flags = ", ".join(f"{k}: {v}" for k, v in table["flag"].value_counts().items())
    core, cpu, wall, counted = hours
    summary = (f"<p>Campaign <code>{_e(layout.root.resolve())}</code>: {len(layout.run_ids())} runs planned, "
               f"{len(table)} processed, {n_ok} with a mu_eff ({_e(flags)}). Friction law: level <b>{_e(document['level'])}"
               f"</b>; {_e(document['trend']['verdict'])}.</p>")
    calibration = read_summary(layout)
    sections = [("Summary", summary)]
    if calibration is not None:
        sections.append(("Calibration", calibration_section(calibration)))
    sections += [("Friction law", _law_section(document)),
                 ("DEM against the paper", _comparison_section(findings)),
                 *([("Tribometer", tribometer)] if tribometer else []),
                 ("Runs", _runs_section(table)),
                 ("Inner state of the layer", inner_section(layout, table)),
                 ("Points (replicates combined)", _points_section(points, points_source)),
                 ("Figures", _figures_section(figures)), ("3D snapshots and ParaView", _snapshots_section(artifacts)),
                 ("Core-hours", f"<p>{core:.4g} core-hours (wall time x MPI ranks, what a cluster bills), {cpu:.4g} "
                                f"CPU-hours used (user + system), {wall:.3g} wall-hours, over {counted} runs, from "
                                f"their state.json.</p>"),
                 ("Provenance", _table(["what", "value"], [[_e(k), _e(v)] for k, v in prov.items()])
                 + f"<details><summary>spec.toml</summary><pre>{_e(spec)}</pre></details>")]
    body = "".join(f"<section id=\"{_e(title.split()[0].lower())}\"><h2>{_e(title)}</h2>{content}</section>"
                   for title, content in sections)
    return (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>Campaign report: "
            f"{_e(layout.root.name)}</title><style>{STYLE}</style></head><body><h1>Campaign report: "
            f"{_e(layout.root.name)}</h1>{body}{CHECK_IMAGES}</body></html>\n")
