#!/usr/bin/env python3
"""Ship a trained planner: copy a run's weights and curves into weights/ and write its manifest.

    python3 tools/weights_manifest.py --run RUNDIR --report REPORTDIR --data DATADIR \
        --name planner_gt_embedded --data-command "topoplan gen-graphs ..." \
        --eval-command "topoplan eval-planner ..." --machine "what ran it"

Reads RUNDIR/{run.json,metrics.jsonl,best.tpw,loss.png,val.png} (from `topoplan train-planner`),
REPORTDIR/report.json (from `topoplan eval-planner --out`) and DATADIR/manifest.json (from
`topoplan gen-graphs`). Writes weights/NAME.tpw, NAME.loss.png, NAME.val.png and NAME.json; the
prose manifest NAME.md is written by hand from these numbers. Standard library only.
"""
import argparse
import hashlib
import json
import os
import shutil
import sys

ACCEPTANCE = {"acc": 0.90, "hspl": 0.95}


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"weights_manifest: cannot read {path}: {e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", required=True)
    ap.add_argument("--report", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--name", required=True)
    ap.add_argument("--data-command", required=True)
    ap.add_argument("--eval-command", required=True)
    ap.add_argument("--machine", required=True)
    ap.add_argument("--out-dir", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "weights"))
    a = ap.parse_args()

    run = load_json(os.path.join(a.run, "run.json"))
    report = load_json(os.path.join(a.report, "report.json"))
    data = load_json(os.path.join(a.data, "manifest.json"))
    epochs = []
    with open(os.path.join(a.run, "metrics.jsonl")) as f:
        for line in f:
            if line.strip():
                epochs.append(json.loads(line))

    os.makedirs(a.out_dir, exist_ok=True)
    tpw = os.path.join(a.out_dir, a.name + ".tpw")
    shutil.copyfile(os.path.join(a.run, "best.tpw"), tpw)
    for curve in ("loss", "val"):
        src = os.path.join(a.run, curve + ".png")
        if os.path.exists(src):
            shutil.copyfile(src, os.path.join(a.out_dir, f"{a.name}.{curve}.png"))
    with open(tpw, "rb") as f:
        blob = f.read()

    neural = report["methods"][0]["test"]
    meets = neural["acc"]["mean"] >= ACCEPTANCE["acc"] and neural["hspl"]["mean"] >= ACCEPTANCE["hspl"]
    args = run.get("args", [])
    manifest = {
        "file": a.name + ".tpw",
        "sha256": hashlib.sha256(blob).hexdigest(),
        "bytes": len(blob),
        "meets_acceptance": meets,
        "acceptance_target": ACCEPTANCE,
        "model": {k: run.get(k) for k in ("config", "N", "M", "H", "R", "gru_layers", "steps", "use_visual",
                                          "input", "aggregation", "parameters")},
        "data": {
            "command": a.data_command,
            "generator": data.get("config"),
            "seed": data.get("seed"),
            "train_graphs": run.get("train_graphs"),
            "val_graphs_used_for_selection": run.get("val_graphs"),
            "test_graphs": report.get("test_graphs"),
        },
        "training": {
            "command": "topoplan train-planner " + " ".join(args),
            "seed": run.get("seed"),
            "threads": run.get("threads"),
            "node_weights": run.get("node_weights"),
            "precision": run.get("precision"),
            "gemm": run.get("gemm"),
            "finished": run.get("finished"),
            "steps": run.get("step"),
            "epochs": run.get("epoch"),
            "best_epoch": run.get("best_epoch"),
            "best_val_pacc2": run.get("best_val_pacc2"),
            "wall_s": run.get("wall_s_total"),
            "machine": a.machine,
            "per_epoch": epochs,
        },
        "evaluation": {"command": a.eval_command, "methods": report["methods"], "sweeps": report.get("sweeps")},
    }
    out = os.path.join(a.out_dir, a.name + ".json")
    with open(out, "w") as f:
        json.dump(manifest, f, indent=1, sort_keys=True)
        f.write("\n")
    acc, hspl = neural["acc"], neural["hspl"]
    print(f"{out}: Acc {acc['mean']:.3f} [{acc['lo']:.3f}, {acc['hi']:.3f}]  "
          f"H-SPL {hspl['mean']:.3f} [{hspl['lo']:.3f}, {hspl['hi']:.3f}]  meets target: {meets}")


if __name__ == "__main__":
    main()
