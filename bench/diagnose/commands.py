"""``bench diagnose``: find the physics a model leaves out (a stable interface).

Exit 0 when the diagnosis completed (whatever it found), 2 on error.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import click

# The diagnosis (scipy.signal, scipy.stats, the model cards) is imported when the command runs,
# not with this module: ``bench diagnose --help`` must not pay for it.


@click.command("diagnose")
@click.option("--model", "model_path", type=click.Path(dir_okay=False), help="Model card YAML.")
@click.option("--case", "case_path", type=click.Path(dir_okay=False),
              help="Test case YAML: its plant (and modelled delay) is the model.")
@click.option("--data", "data_path", required=True, type=click.Path(dir_okay=False),
              help="Record: CSV (time + columns) or MCAP (signals as TOPIC:FIELD).")
@click.option("--input", "input_name", help="Record signal of the input (default: the card's input).")
@click.option("--output", "output_names", multiple=True,
              help="Record signal(s) of the output(s) (default: the card's output).")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON on stdout.")
@click.option("-o", "out_card", type=click.Path(dir_okay=False),
              help="Write the augmented model card here.")
@click.option("--report", "report_dir", type=click.Path(file_okay=False),
              help="Write plots and an HTML report into this folder.")
@click.option("--window-s", default=1.0, show_default=True, type=float,
              help="Free-response window length [s].")
@click.option("--effects", "effects", default=None,
              help="Comma-separated subset of the catalogue to search.")
@click.option("--recheck", "recheck_dir", type=click.Path(file_okay=False),
              help="Vehicle cards: re-run the test cases in this folder that fly the vehicle on "
                   "the corrected vehicle and print which spec verdicts and metrics change.")
def diagnose(model_path, case_path, data_path, input_name, output_names, as_json, out_card,
             report_dir, window_s, effects, recheck_dir):
    """Replay the record's input through the model, locate the mismatch, name the missing
    physics, and show the fit improve.

    \b
    bench diagnose --model roll.yaml --data flight.csv --json -o roll_aug.yaml --report rep/
    bench diagnose --case testcases/roll_lqg.yaml --data logs/roll_lqg.mcap
    bench diagnose --model quad.yaml --data flight.csv -o quad_fixed.yaml --recheck testcases/
    """
    from bench.diagnose.core import diagnose as run
    from bench.errors import ConfigError
    from bench.plants.cards import load_card, write_card
    from bench.signals import load_signals

    if bool(model_path) == bool(case_path):
        raise ConfigError("bench diagnose: give exactly one of --model CARD.yaml or --case CASE.yaml")
    if window_s <= 0:
        raise ConfigError(f"--window-s: expected a positive number of seconds, got {window_s}")
    if case_path:
        from bench.diagnose.case import card_from_case

        card, sig_in, sig_out = card_from_case(case_path)
    else:
        card = load_card(model_path)
        sig_in, sig_out = card.input, card.outputs
    names = [e.strip() for e in effects.split(",") if e.strip()] if effects else None
    if card.kind == "vehicle":
        if input_name:
            raise ConfigError("--input: a vehicle card names its four command columns itself "
                              "(input:, signals:)")
        if output_names:
            card = card.model_copy(update={"output": list(output_names)})
        wanted = [card.column(p) for p in card.inputs + card.outputs]
        signals = load_signals(data_path, wanted if data_path.lower().endswith(".mcap") else None)
        d = run(card, signals, window_s=window_s, effects=names)
    else:
        sig_in = input_name or sig_in
        sig_out = list(output_names) or list(sig_out)
        signals = load_signals(data_path, [sig_in, *sig_out]
                               if data_path.lower().endswith(".mcap") else None)
        d = run(card, signals, input_name=sig_in, output_names=sig_out, window_s=window_s,
                effects=names)
    if recheck_dir and card.kind != "vehicle":
        raise ConfigError("--recheck: flies the cases of a vehicle; give --model a card of kind: "
                          "vehicle")
    doc = d.to_json()
    if out_card:
        write_card(d.augmented_card(), out_card)
    if report_dir:
        from bench.diagnose.report import write_report

        write_report(d, report_dir)
    lines = []
    if recheck_dir:
        from bench.diagnose.recheck import recheck, summary

        with tempfile.TemporaryDirectory() as tmp:
            fixed = Path(out_card) if out_card else write_card(d.augmented_card(),
                                                               Path(tmp) / "corrected.yaml")
            rows = recheck(fixed, card, recheck_dir)
        doc["recheck"] = rows
        lines = summary(rows)
    _table(doc)
    if recheck_dir:
        click.echo(f"recheck on the diagnosed vehicle ({len(lines)} case(s) fly it):", err=True)
        for line in lines:
            click.echo(f"  {line}", err=True)
    if as_json:
        click.echo(json.dumps(doc, indent=2))


def _table(doc: dict) -> None:
    """Human summary on stderr."""
    from bench.diagnose.core import leftover_misfit

    e = click.echo
    e(f"verdict: {doc['verdict']}", err=True)
    for eff in doc["effects"]:
        params = eff["parameters"]
        where = "".join(f"[{k}={params[k]}]" for k in ("axis", "output", "motor") if k in params)
        nums = {k: v for k, v in params.items() if k not in ("axis", "output", "motor")}
        ci = eff["evidence"].get("ci95")
        band = f"95 % [{ci[0]:.4g}, {ci[1]:.4g}]" if ci else ""
        vals = ", ".join(f"{k} = {v:.6g}" for k, v in nums.items() if v is not None)
        support = "" if eff["delta_bic"] is None else f"ΔBIC {eff['delta_bic']:.1f}"
        e(f"  {eff['name'] + where:<30} {vals:<34} {band:<24} {support}", err=True)
        if eff["delta_bic"] is None:  # found from the record's values, not by a fit
            e(f"    {eff['evidence']['summary']}", err=True)
        if eff["name"] == "pole_error" or "modelled" in eff["evidence"]:
            e(f"    {eff['evidence']['summary'].split(' -- ')[-1].split('; BIC')[0]}", err=True)
        if eff["evidence"].get("trend", {}).get("drifts"):
            e(f"    drifts: {eff['evidence']['trend']['summary']}", err=True)
    for alt in doc["alternatives"]:
        names = " + ".join(x["evidence"].get("label", x["name"]) for x in alt["effects"])
        e(f"  tied: {names}  (BIC gap {alt['bic_gap']:.1f})", err=True)
    if doc.get("unexplained"):
        u = doc["unexplained"]
        where = ", ".join(f"{w['t0']:.1f}-{w['t1']:.1f} s" for w in u.get("windows", [])[:4])
        if u.get("residual_structured", True):
            e(f"  unexplained: the {u['output']} residual ({u.get('axis') or '-'} axis) still "
              f"follows {u['signal']} (correlation {u['correlation']:+.3f}, z = {u['z']:.1f})"
              f"{'; most in ' + where if where else ''}", err=True)
        if u.get("story_incomplete"):
            e(f"  unexplained: that structure's rms is {u['amplitude']:.2f} x the {u['output']} "
              "sensor's noise -- the found set is not the whole story (the nearest catalogue "
              "set is listed above)", err=True)
        if u.get("parameters_change"):
            e("  unexplained: the found set holds only with other values in other parts of the "
              "flight (no constant effect of the catalogue is the physics): "
              + "; ".join(u["parameters_change"]), err=True)
    fit = doc.get("fit")
    if fit:
        e(f"fit % per output (windowed | free run, {fit['segment_s']:g} s segments), "
          f"before -> after:", err=True)
        for o, f in fit["outputs"].items():
            e(f"  {o:<8} {_pct(f['windowed_before'])} -> {_pct(f['windowed_after'])}   |   "
              f"{_pct(f['free_run_before'])} -> {_pct(f['free_run_after'])}", err=True)
    e(f"NRMSE held-out {doc['nrmse_before']:.4f} -> {doc['nrmse_after']:.4f}  "
      f"(fit {doc['fit_percent_before']:.1f} % -> {doc['fit_percent_after']:.1f} %)", err=True)
    e(f"flagged windows: {len(doc['windows'])}, coherent bands: {len(doc['bands'])}, "
      f"run time {doc['runtime_s']:.2f} s", err=True)
    warning = leftover_misfit(doc)
    if warning:
        e(f"note: {warning}", err=True)
    e("candidates (best first):", err=True)
    why = {"valid": "", "unsupported": "  (not significant)",
           "negligible": f"  (negligible: < {100 * doc['settings']['relevance_min']:g} % of the signal)"}
    why["at_bound"] = "  (at its search bound: does not fit)"
    why["subordinate"] = (f"  (subordinate: < {100 * doc['settings'].get('share_min', 0):g} % of its "
                          "strongest member)")
    why["negligible_rival"] = "  (negligible adjustments fit as well)"
    for c in doc["candidates"][:8]:
        label = " + ".join(c["effects"]) or "(nominal)"
        e(f"  {label:<48} ΔBIC {c['delta_bic']:>10.1f}{why.get(c['status'], '')}", err=True)


def _pct(v) -> str:
    return "    -  " if v is None else f"{v:6.1f}"
