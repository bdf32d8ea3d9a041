"""The diagnosis report: overlay, residuals with flagged windows, spectra, candidate table.

Writes ``DIR/index.html`` (self-contained: PNGs embedded) plus the PNGs, ``candidates.csv``
and ``diagnosis.json``.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
from pathlib import Path

import numpy as np

from bench.diagnose.core import leftover_misfit


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def write_report(d, out_dir) -> Path:
    """Write the report of Diagnosis ``d`` into ``out_dir``; return the HTML path."""
    if hasattr(d, "corrected_card"):
        return write_vehicle_report(d, out_dir)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy import signal

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = d.to_json()
    r = d.replay
    rec = d.record
    t = rec.t[:r.n_used]
    best = d.explanation.best.params
    y = rec.Y[:, :r.n_used]
    yh0 = r.prediction({})
    yh1 = r.prediction(best) if best else yh0
    e0 = y - yh0
    e1 = y - yh1
    images = {}

    fig, ax = plt.subplots(len(rec.output_names), 1, figsize=(10, 3.2 * len(rec.output_names)),
                           squeeze=False)
    for i, name in enumerate(rec.output_names):
        a = ax[i, 0]
        a.plot(t, y[i], color="0.3", lw=0.8, label="record")
        a.plot(t, yh0[i], color="tab:red", lw=0.8, label="nominal model")
        if best:
            a.plot(t, yh1[i], color="tab:blue", lw=0.8, ls="--", label="augmented model")
        a.set_ylabel(name)
        a.legend(loc="upper right", fontsize=8)
    ax[-1, 0].set_xlabel("time [s]")
    ax[0, 0].set_title("Record vs models (each window with its free initial response)")
    images["overlay.png"] = _png(fig)
    plt.close(fig)

    fig, ax = plt.subplots(len(rec.output_names), 1, figsize=(10, 3 * len(rec.output_names)),
                           squeeze=False)
    for i, name in enumerate(rec.output_names):
        a = ax[i, 0]
        a.plot(t, e0[i], color="tab:red", lw=0.6, label="residual, nominal")
        a.plot(t, e1[i], color="tab:blue", lw=0.6, label="residual, augmented")
        for w in doc["windows"]:
            if w["signal"] == name:
                a.axvspan(w["t0"], w["t1"], color="orange", alpha=0.25)
        a.set_ylabel(f"{name} residual")
        a.legend(loc="upper right", fontsize=8)
    ax[-1, 0].set_xlabel("time [s] (shaded: residual above the noise floor)")
    images["residuals.png"] = _png(fig)
    plt.close(fig)

    fig, ax = plt.subplots(1, 1, figsize=(10, 3.5))
    nper = min(256, max(32, r.n_used // 8))
    f, p0 = signal.welch(e0[0], fs=1 / rec.h, nperseg=nper)
    _, p1 = signal.welch(e1[0], fs=1 / rec.h, nperseg=nper)
    ax.semilogy(f, p0, color="tab:red", label="residual, nominal")
    ax.semilogy(f, p1, color="tab:blue", label="residual, augmented")
    for b in doc["bands"]:
        ax.axvspan(b["f0_hz"], b["f1_hz"], color="orange", alpha=0.25)
    ax.set_xlabel("frequency [Hz] (shaded: residual coherent with the input)")
    ax.set_ylabel("PSD")
    ax.legend(fontsize=8)
    images["spectra.png"] = _png(fig)
    plt.close(fig)

    for k, v in images.items():
        (out / k).write_bytes(v)
    with (out / "candidates.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["effects", "parameters", "delta_bic", "valid", "status", "relevance"])
        for c in doc["candidates"]:
            w.writerow(["+".join(c["effects"]) or "nominal", json.dumps(c["parameters"]),
                        c["delta_bic"], c["valid"], c["status"], json.dumps(c["relevance"])])
    (out / "diagnosis.json").write_text(json.dumps(doc, indent=2))

    rows = "".join(
        f"<tr><td>{html.escape(' + '.join(c['effects']) or '(nominal)')}</td>"
        f"<td>{html.escape(', '.join(f'{k}={v:.4g}' for k, v in c['parameters'].items()))}</td>"
        f"<td>{c['delta_bic']:.1f}</td><td>{'yes' if c['valid'] else c['status']}</td></tr>"
        for c in doc["candidates"])
    warning = leftover_misfit(doc)
    effs = "".join(f"<li><b>{html.escape(e['name'])}</b>: {html.escape(e['evidence']['summary'])}</li>"
                   for e in doc["effects"]) or "<li>none</li>"
    alts = "".join(f"<li>{html.escape(' + '.join(x['name'] for x in a['effects']))} "
                   f"(BIC gap {a['bic_gap']:.1f})</li>" for a in doc["alternatives"])
    imgs = "".join(f'<h2>{k[:-4]}</h2><img src="data:image/png;base64,'
                   f'{base64.b64encode(v).decode()}" style="max-width:100%">' for k, v in images.items())
    note = f"<p><b>Note:</b> {html.escape(warning)}.</p>" if warning else ""
    tied = f"<h2>Tied alternatives</h2><ul>{alts}</ul>" if alts else ""
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>bench diagnose</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:auto}}td,th{{padding:2px 8px;text-align:left}}
table{{border-collapse:collapse}}tr:nth-child(even){{background:#f4f4f4}}</style></head><body>
<h1>Diagnosis: {html.escape(doc['verdict'])}</h1>
<p>Model <code>{html.escape(doc['model']['name'])}</code> ({html.escape(doc['model']['kind'])}),
input <code>{html.escape(doc['model']['input'])}</code>, outputs
<code>{html.escape(', '.join(doc['model']['outputs']))}</code>; {doc['record']['samples']} samples
at {doc['record']['step_s'] * 1e3:.2f} ms.</p>
<p>Held-out NRMSE {doc['nrmse_before']:.4f} &rarr; {doc['nrmse_after']:.4f}
(fit {doc['fit_percent_before']:.1f} % &rarr; {doc['fit_percent_after']:.1f} %).
Run time {doc['runtime_s']:.2f} s.</p>
<h2>Effects</h2><ul>{effs}</ul>{note}{tied}
{imgs}
<h2>Candidates (best BIC first)</h2><table><tr><th>effects</th><th>parameters</th>
<th>&Delta;BIC vs nominal</th><th>significant</th></tr>{rows}</table>
<h2>Residual checks</h2><pre>{html.escape(json.dumps(doc['residual_checks'], indent=1))}</pre>
</body></html>"""
    p = out / "index.html"
    p.write_text(page, encoding="utf-8")
    return p


def write_vehicle_report(d, out_dir) -> Path:
    """The report of a whole-vehicle diagnosis: per output, the record beside the nominal and
    the corrected vehicle flown free (one state per segment) and the windowed residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = d.to_json()
    r = d.replay
    t = r.rec.t[r.used]
    y = r.rec.Y[:, r.used]
    f0, f1 = d.predictions["free_run"]
    w0, w1 = d.predictions["windowed"]
    names = r.names
    images = {}
    fig, ax = plt.subplots(len(names), 1, figsize=(10, 2.2 * len(names)), squeeze=False, sharex=True)
    for i, name in enumerate(names):
        a = ax[i, 0]
        a.plot(t, y[i], color="0.3", lw=0.8, label="record")
        a.plot(t, f0[i], color="tab:red", lw=0.8, label="nominal vehicle")
        if doc["effects"]:
            a.plot(t, f1[i], color="tab:blue", lw=0.8, ls="--", label="corrected vehicle")
        lo, hi = np.nanmin(y[i]), np.nanmax(y[i])
        pad = 0.5 * (hi - lo) + 1e-9
        a.set_ylim(lo - pad, hi + pad)  # a diverging nominal vehicle is clipped, not the record
        fit = doc["fit"]["outputs"][name]
        a.set_ylabel(name)
        a.set_title(f"free run fit {fit['free_run_before']} % -> {fit['free_run_after']} %",
                    fontsize=8, loc="right")
    ax[0, 0].legend(loc="upper left", fontsize=8)
    ax[-1, 0].set_xlabel(f"time [s] (one state per {doc['fit']['segment_s']:g} s segment)")
    images["overlay.png"] = _png(fig)
    plt.close(fig)
    fig, ax = plt.subplots(len(names), 1, figsize=(10, 2.0 * len(names)), squeeze=False, sharex=True)
    for i, name in enumerate(names):
        a = ax[i, 0]
        a.plot(t, y[i] - w0[i], color="tab:red", lw=0.6, label="residual, nominal")
        a.plot(t, y[i] - w1[i], color="tab:blue", lw=0.6, label="residual, corrected")
        for w in doc["windows"]:
            if w["signal"] == name:
                a.axvspan(w["t0"], w["t1"], color="orange", alpha=0.25)
        a.set_ylabel(f"{name}")
    ax[0, 0].legend(loc="upper right", fontsize=8)
    ax[-1, 0].set_xlabel("time [s] (each window its own state; shaded: above the noise floor)")
    images["residuals.png"] = _png(fig)
    plt.close(fig)
    for k, v in images.items():
        (out / k).write_bytes(v)
    (out / "diagnosis.json").write_text(json.dumps(doc, indent=2))
    with (out / "candidates.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["effects", "parameters", "delta_bic", "valid", "status"])
        for c in doc["candidates"]:
            w.writerow(["+".join(c["effects"]) or "nominal", json.dumps(c["parameters"]),
                        c["delta_bic"], c["valid"], c["status"]])
    effs = "".join(f"<li><b>{html.escape(e['evidence']['label'])}</b>: "
                   f"{html.escape(e['evidence']['summary'])}</li>" for e in doc["effects"]) \
        or "<li>none</li>"
    u = doc.get("unexplained")
    note = ""
    if u and u.get("residual_structured", True):
        note = (f"<p><b>Unexplained:</b> the {html.escape(u['output'])} residual still follows "
                f"{html.escape(str(u['signal']))} (correlation {u['correlation']:+.3f}, z = "
                f"{u['z']:.1f})"
                + (f"; its rms is {u['amplitude']:.2f} × the sensor's noise: the found set is "
                   "not the whole story" if u.get("story_incomplete") else "") + ".</p>")
    if u and u.get("parameters_change"):
        note += ("<p><b>Unexplained:</b> the found set holds only with other values in other "
                 "parts of the flight: " + html.escape("; ".join(u["parameters_change"])) + "</p>")
    rows = "".join(
        f"<tr><td>{html.escape(o)}</td><td>{f['windowed_before']}</td><td>{f['windowed_after']}"
        f"</td><td>{f['free_run_before']}</td><td>{f['free_run_after']}</td></tr>"
        for o, f in doc["fit"]["outputs"].items())
    cands = "".join(
        f"<tr><td>{html.escape(' + '.join(c['effects']) or '(nominal)')}</td>"
        f"<td>{c['delta_bic']}</td><td>{html.escape(c['status'])}</td></tr>"
        for c in doc["candidates"])
    imgs = "".join(f'<h2>{k[:-4]}</h2><img src="data:image/png;base64,'
                   f'{base64.b64encode(v).decode()}" style="max-width:100%">' for k, v in images.items())
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>bench diagnose</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:auto}}td,th{{padding:2px 8px;text-align:left}}
table{{border-collapse:collapse}}tr:nth-child(even){{background:#f4f4f4}}</style></head><body>
<h1>Vehicle diagnosis: {html.escape(doc['verdict'])}</h1>
<p>Vehicle card <code>{html.escape(doc['model']['name'])}</code> ({html.escape(doc['model']['rig'])}),
{doc['record']['samples']} samples at {doc['record']['step_s'] * 1e3:.2f} ms. Run time
{doc['runtime_s']:.1f} s (CPU {doc['cpu_s']:.1f} s).</p>
<h2>Effects</h2><ul>{effs}</ul>{note}
<h2>Fit % per output</h2><table><tr><th>output</th><th>windowed, nominal</th><th>windowed, corrected</th>
<th>free run, nominal</th><th>free run, corrected</th></tr>{rows}</table>
{imgs}
<h2>Candidates (best BIC first)</h2><table>
<tr><th>effects</th><th>&Delta;BIC vs nominal</th><th>status</th></tr>
{cands}</table></body></html>"""
    p = out / "index.html"
    p.write_text(page, encoding="utf-8")
    return p
