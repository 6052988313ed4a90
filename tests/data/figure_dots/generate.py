#!/usr/bin/env python3
"""Golden figures of exobench's figure module (src/figure/): the input
figures, and what a reader must find in each one's SVG, worked out here
from the figure's data alone, not from exobench's output.

input/figures.json holds the figures (as `exobench::figure::Figure` reads
them); expected/structure.json, per figure:
- title: the SVG's <title>;
- desc: its <desc>, the alt text: the title, the subtitle, the axes and which way is
  better, a note when every value is equal, then per category every
  group's value (four significant digits) and interval;
- whiskers: per group (in the palette's order), how many polylines of six
  points (cap, bar, cap) in its colour: one per value with an interval,
  and no other line in a group's colour, so none joins two categories;
- markers: per group, its colour, its shape (`circle`, or the polygon's
  corners) and how many (one per value, one in the legend);
- texts: what must be written somewhere in the picture.

    python3 tests/data/figure_dots/generate.py
"""
import json
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))

# Okabe and Ito's palette as plotters writes it, and the shapes in order.
PALETTE = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"]
SHAPES = ["circle", 3, 4, 4, 3, 5]

CATEGORIES = [
    {"label": "FSM, 1 km/h, treadmill", "id": "02"},
    {"label": "FSM, 3.5 km/h, treadmill", "id": "03"},
    {"label": "sFSM, overground", "id": "07"},
]


def dot(value, lo=None, hi=None):
    return {"value": value, "interval": None if lo is None else [lo, hi]}


FIGURES = {
    "board": {
        "title": "Transition torque jerk, transition peak rate (N.m/s) per condition",
        "subtitle": "Each submission's mean over 4 subjects. Whiskers: 95 % interval of the mean (t interval).",
        "x_label": "condition",
        "y_label": "transition torque jerk, transition peak rate (N.m/s)",
        "better": "lower",
        "plot": {
            "dots": {
                "categories": CATEGORIES,
                "groups": [
                    {"name": "Lab A: fsm, fsr", "points": [dot(1666.25, 0.5, 3331.75), dot(4587.5, 3801.2, 5373.8), dot(3843.1, 2893.0, 4793.2)]},
                    {"name": "Lab B: sfsm, fsr", "points": [None, dot(1107.9), dot(652.04, 500.6, 803.48)]},
                    {"name": "Lab C: blend, mlp", "points": [dot(0.012345, 0.0101, 0.0146), None, None]},
                ],
            }
        },
    },
    "equal": {
        "title": "Phase accuracy, all (%) per condition",
        "subtitle": "Each submission's mean over 3 subjects.",
        "x_label": "condition",
        "y_label": "phase accuracy, all (%)",
        "better": "higher",
        "plot": {
            "dots": {
                "categories": CATEGORIES,
                "groups": [
                    {"name": "Lab A: fsm, fsr", "points": [dot(100.0, 100.0, 100.0)] * 3},
                    {"name": "Lab B: sfsm, fsr", "points": [dot(100.0)] * 3},
                ],
            }
        },
    },
}


def shortest(v):
    """A float's shortest text, integers without a point (as exobench writes numbers)."""
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def tick(v):
    r = round(v * 1e6) / 1e6
    return shortest(0.0 if r == 0 else r)


def short(v):
    """Four significant digits, integers from 1000, no trailing zeros."""
    digits = 0 if v == 0 else 3 - math.floor(math.log10(abs(v)))
    r = f"{v:.{min(max(digits, 0), 12)}f}"
    if "." in r:
        r = r.rstrip("0").rstrip(".")
    return "0" if set(r.lstrip("-")) <= {"0"} else r


def values(fig):
    out = []
    for g in fig["plot"]["dots"]["groups"]:
        for p in g["points"]:
            if p is not None:
                lo, hi = p["interval"] or (p["value"], p["value"])
                out += [p["value"], lo, hi]
    return out


def equal_note(fig):
    v = values(fig)
    lo, hi = min(v), max(v)
    if len(v) > 1 and hi - lo <= 1e-9 * max(abs(lo), abs(hi), 1e-300):
        return f"All values are equal: {tick(lo)}."
    return None


def desc(fig):
    said = [fig["title"].rstrip(".") + "."]
    if fig["subtitle"]:
        said.append(fig["subtitle"].rstrip(".") + ".")
    better = {"higher": ", higher is better", "lower": ", lower is better", None: ""}[fig["better"]]
    said.append(f"y: {fig['y_label']}{better}; x: {fig['x_label']}.")
    if equal_note(fig):
        said.append(equal_note(fig))
    d = fig["plot"]["dots"]
    for i, c in enumerate(d["categories"]):
        ident = f" ({c['id']})" if c["id"] and c["id"] != c["label"] else ""
        vals = []
        for g in d["groups"]:
            p = g["points"][i]
            if p is None:
                continue
            iv = f" [{short(p['interval'][0])}, {short(p['interval'][1])}]" if p["interval"] else ""
            vals.append(f"{g['name']} {short(p['value'])}{iv}")
        said.append(f"{c['label']}{ident}: {', '.join(vals) if vals else 'no values'}.")
    return " ".join(said)


def structure(fig):
    groups = fig["plot"]["dots"]["groups"]
    texts = [fig["title"], fig["x_label"], fig["y_label"]]
    texts += [g["name"] for g in groups]
    texts += [f"({c['id']})" for c in fig["plot"]["dots"]["categories"]]
    texts.append({"higher": "Higher is better ↑", "lower": "Lower is better ↓"}[fig["better"]])
    if equal_note(fig):
        texts.append(equal_note(fig))
    return {
        "title": fig["title"],
        "desc": desc(fig),
        "whiskers": [
            {"colour": PALETTE[k], "count": sum(1 for p in g["points"] if p and p["interval"])}
            for k, g in enumerate(groups)
        ],
        "markers": [
            {
                "colour": PALETTE[k],
                "shape": SHAPES[k % len(SHAPES)],
                "count": sum(1 for p in g["points"] if p) + 1,
            }
            for k, g in enumerate(groups)
        ],
        "texts": texts,
    }


def write(rel, data):
    path = os.path.join(HERE, rel)
    with open(path, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=1, ensure_ascii=False)
        f.write("\n")


write("input/figures.json", FIGURES)
write("expected/structure.json", {name: structure(fig) for name, fig in FIGURES.items()})
