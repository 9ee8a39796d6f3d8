"""One self-contained HTML page per plan: summary, configurations, parts, Pareto front.

The page is built from the plan's JSON dict (the same data as ``plan.json``) and PNG
renders; images are embedded as data URIs, so the file opens offline and can be mailed.
"""

from __future__ import annotations

import base64
import html
import io
import json

__all__ = ["report_html", "pareto_png"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2rem auto;
max-width:1100px;color:#222;line-height:1.4;padding:0 1rem}
h1{font-size:1.6rem;margin-bottom:.2rem}h2{margin-top:2rem;border-bottom:2px solid #ddd}
h3{margin:.2rem 0}
table{border-collapse:collapse;margin:.6rem 0}th,td{border:1px solid #ccc;padding:.25rem .55rem;
text-align:left;vertical-align:top}th{background:#f3f3f3}td.num{text-align:right}
.cfg{border:1px solid #ddd;border-radius:8px;padding:1rem;margin:1rem 0}
.renders img{width:48%;border:1px solid #eee;margin-right:1%}
.muted{color:#666}.bad{color:#b00}.ok{color:#070}
code{background:#f6f6f6;padding:0 .2rem}
.legend span{display:inline-block;padding:0 .5rem;margin-right:.4rem;border-radius:3px;color:#fff}
"""


def _img(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _table(headers, rows, numeric=()) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = []
    for row in rows:
        cells = []
        for i, value in enumerate(row):
            cls = ' class="num"' if i in numeric else ""
            cells.append(f"<td{cls}>{value}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _fmt(value, digits=2) -> str:
    if value is None:
        return "&ndash;"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return html.escape(str(value))


def _reasons(reasons: dict) -> str:
    """Refusal counts as text, by step (grasp search, configurations, motion) and rule."""
    parts = []
    for step, counts in reasons.items():
        if isinstance(counts, dict):
            text = ", ".join(f"{rule} {n}" for rule, n in counts.items() if n)
            if text:
                parts.append(f"{step}: {text}")
        elif counts:
            parts.append(f"{step} {counts}")
    return "; ".join(parts)


def pareto_png(pareto: list, chosen: int | None = None, setup_front=None) -> bytes | None:
    """Plot the Pareto fronts: utility and parts gripped per number of configurations.

    Where the plan has one, utility against setup time is drawn beside it (one figure).
    """
    points = [p for p in pareto if "utility" in p]
    front = [p for p in (setup_front or []) if "utility" in p]
    if not points and not front:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = int(bool(points)) + int(bool(front))
    fig, grid = plt.subplots(1, panels, figsize=(6 * panels, 3.2), dpi=100, squeeze=False)
    axes = list(grid[0])
    if points:
        ax = axes.pop(0)
        k = [p["configurations"] for p in points]
        utility = [p["utility"] for p in points]
        gripped = [p["gripped"] for p in points]
        ax.plot(k, utility, "o-", color="#3c6ec8", label="total utility")
        ax.set_xlabel("configurations (at most)")
        ax.set_ylabel("total utility", color="#3c6ec8")
        ax.set_xticks(k)
        twin = ax.twinx()
        twin.plot(k, gripped, "s--", color="#f5962a", label="parts gripped")
        twin.set_ylabel("parts gripped", color="#f5962a")
        if chosen is not None and chosen in k:
            ax.axvline(chosen, color="#888", linestyle=":", linewidth=1)
    if front:
        ax = axes.pop(0)
        seconds = [p["setup_time"] for p in front]
        utility = [p["utility"] for p in front]
        ax.step(seconds, utility, where="post", color="#3c6ec8", linewidth=1)
        proven = [p.get("status") == "OPTIMAL" for p in front]
        for x, y, ok, p in zip(seconds, utility, proven, front, strict=True):
            ax.plot(x, y, "o" if ok else "o", mfc="#3c6ec8" if ok else "white", color="#3c6ec8")
            ax.annotate(
                f"{p['gripped']} parts, {len(p['configurations'])} cfg",
                (x, y),
                textcoords="offset points",
                xytext=(4, -10),
                fontsize=7,
            )
            if p.get("plan"):
                ax.axvline(x, color="#888", linestyle=":", linewidth=1)
        ax.set_xlabel("setup time, s (changeovers in the best order)")
        ax.set_ylabel("total utility")
        ax.set_title("utility against setup time (hollow: not proven)", fontsize=9)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()


def _operations(ops: dict) -> str:
    return ", ".join(f"{n} {op.replace('_', ' ')}" for op, n in ops.items())


def _shop_floor(plan: dict, number: int) -> list:
    """Return the setup times, the MTM table, stock and cost, and the schedule of a plan."""
    out = []
    setup = plan.get("setup")
    configs = plan.get("configurations", [])
    if setup:
        out.append(f"<h2 id='setup-{number}'>Setup times</h2>")
        rows = []
        for c in configs:
            s = c.get("setup", {})
            change = s.get("changeover") or {}
            rows.append(
                [
                    html.escape(c["id"]),
                    _fmt(s.get("build", {}).get("time"), 1),
                    html.escape(str(change.get("from", "&ndash;") or "&ndash;")),
                    _fmt(change.get("time"), 1),
                    html.escape(_operations(change.get("operations", {}))),
                ]
            )
        out.append(
            _table(
                ["configuration", "build s", "changeover from", "changeover s", "operations"],
                rows,
                numeric=(1, 3),
            )
        )
        order = "proven least" if setup.get("order") == "exact" else "greedy"
        out.append(
            f"<p>Total setup time over the setup order ({order}): "
            f"<b>{setup['time']:.1f} s</b> in {setup['changeovers']} changeover(s), both "
            "fingers. The assembly sheets (assembly.html) list each changeover's steps.</p>"
        )
        table = setup.get("table", {})
        tmu = table.get("s_per_tmu", 0.036)
        rows = []
        for op, codes in table.get("operations", {}).items():
            total = sum(table["blocks"][c] for c in codes)
            rows.append(
                [
                    html.escape(op.replace("_", " ")),
                    html.escape(" ".join(codes)),
                    _fmt(float(total), 1),
                    _fmt(total * tmu, 2),
                ]
            )
        out.append(
            f"<p class='muted'>MTM-1 building blocks (1 TMU = {tmu} s) from "
            f"{html.escape(table.get('file', ''))}: {html.escape(table.get('source', ''))}. "
            f"Assumed: {html.escape(', '.join(table.get('assumed', [])) or 'nothing')}.</p>"
        )
        out.append(_table(["operation", "MTM blocks", "TMU", "seconds"], rows, numeric=(2, 3)))
    stock = plan.get("stock")
    if stock:
        out.append(f"<h2 id='stock-{number}'>Stock and cost</h2>")
        priced = "cost" in stock
        rows = []
        for item in stock.get("modules", []):
            row = [
                html.escape(item["module"]),
                item["right"],
                item["left"],
                item["total"],
                item["kit_per_finger"],
                "yes" if item["enough"] else "<span class='bad'>no</span>",
            ]
            if priced:
                row.append(_fmt(item.get("price")))
            rows.append(row)
        headers = ["module", "right finger", "left finger", "in all", "kit, per finger", "enough"]
        out.append(
            "<p>The modules to hold so that every configuration can be built: for each, the "
            "most any one configuration uses.</p>"
        )
        out.append(
            _table(headers + (["price"] if priced else []), rows, numeric=(1, 2, 3, 4, 6))
        )
        if priced:
            missing = stock.get("unpriced") or []
            note = f" (no price for {html.escape(', '.join(missing))})" if missing else ""
            out.append(
                f"<p>The finger set costs <b>{stock['cost']:.2f} "
                f"{html.escape(stock.get('currency', ''))}</b>{note}.</p>"
            )
    schedule = plan.get("schedule")
    if schedule:
        out.append(f"<h2 id='schedule-{number}'>Production schedule</h2>")
        how = {"given": "in the file's order", "exact": "reordered for the least setup time"}
        out.append(
            f"<p>{html.escape(schedule['file'])}, "
            f"{how.get(schedule['order'], 'reordered (greedy)')}: first "
            f"{html.escape(str(schedule.get('first')))} (built in "
            f"{schedule['build_time']:.1f} s), {len(schedule['changeovers'])} changeover(s) "
            f"taking <b>{schedule['setup_time']:.1f} s</b>, gripping "
            f"<b>{schedule['gripping_time']:.1f} s</b>.</p>"
        )
        changes = {c["row"]: c for c in schedule["changeovers"]}
        lines: list = []
        for k, r in enumerate(schedule["rows"]):
            change = changes.get(k)
            lines.append(
                [
                    k + 1,
                    html.escape(r["part"]),
                    r["lot"],
                    html.escape(str(r["configuration"] or "not gripped")),
                    _fmt(r.get("cycle_time"), 3),
                    "" if change is None else f"{change['from']} &rarr; {change['to']}: "
                    f"{change['time']:.1f} s",
                ]
            )
        out.append(
            _table(
                ["#", "part", "lot", "configuration", "cycle s per piece", "changeover before"],
                lines,
                numeric=(0, 2, 4),
            )
        )
    return out


def report_html(plans, renders=None, title: str | None = None, scenes=None) -> str:
    """Return the report page of one or more plans.

    Parameters
    ----------
    plans : dict or list of dict
        Plans as written to ``plan.json``.
    renders : dict or list of dict, optional
        Per plan ``{configuration id: {"front": png bytes, "iso": png bytes}}``.
    title : str, optional
    """
    if isinstance(plans, dict):
        plans, renders = [plans], [renders or {}]
        scenes = [scenes] if isinstance(scenes, dict) else scenes
    renders = renders or [{} for _ in plans]
    scenes = scenes or [{} for _ in plans]
    viewers = any(scenes)
    if title is None:
        title = _title(plans[0]) if len(plans) == 1 else f"fingerplan: {len(plans)} plans"
    head = ""
    if viewers:
        from fingerplan.report.viewer import viewer_head

        head = viewer_head()
    out = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style>{head}</head><body>",
        f"<h1>{html.escape(title)}</h1>",
    ]
    if len(plans) > 1:
        out.append("<ul>")
        for i, plan in enumerate(plans):
            out.append(f"<li><a href='#plan-{i}'>{html.escape(_title(plan))}</a></li>")
        out.append("</ul>")
    for i, (plan, pics, glbs) in enumerate(zip(plans, renders, scenes, strict=True)):
        out.append(f"<section id='plan-{i}'>")
        if len(plans) > 1:
            out.append(f"<h1>{html.escape(_title(plan))}</h1>")
        out.extend(_section(plan, pics or {}, i, glbs or {}))
        out.append("</section>")
    out.append(
        f"<p class='muted'>fingerplan {html.escape(str(plans[0].get('fingerplan', '')))}; "
        "lengths in mm, forces in N, masses in kg, times in s.</p>"
    )
    if viewers:
        from fingerplan.report.viewer import THREE_VERSION, viewer_script

        out.append(
            f"<p class='muted'>3-D views: three.js {THREE_VERSION} (MIT licence, "
            "&copy; 2010-2024 three.js authors), embedded in this page.</p>"
        )
        out.append(viewer_script())
    out.append("</body></html>")
    return "\n".join(out)


def _title(plan: dict) -> str:
    parts = plan.get("parts", [])
    kit = plan.get("kit", {}).get("name", "?")
    gripper = plan.get("gripper", {}).get("name", "?")
    return f"fingerplan: {len(parts)} parts, {gripper}, kit {kit}"


def _inserts_section(plan: dict, cid: str, renders: dict) -> list:
    """Return the HTML of a configuration's fingertip inserts (none: nothing)."""
    inserts = [i for i in plan.get("inserts", []) if i.get("configuration") == cid]
    outcomes = [o for o in plan.get("insert_parts", []) if o.get("configuration") == cid]
    if not inserts and not outcomes:
        return []
    out = ["<p>Fingertip inserts (STL files in the fingertip's frame):</p>"]
    rows = []
    for i in inserts:
        areas = ", ".join(
            f"{s['part']} {s.get('contact_area', 0):.0f} mm²" for s in i.get("served", [])
        )
        rows.append(
            [
                html.escape(i["id"]),
                html.escape(i.get("file", "")),
                _fmt(i.get("volume"), 0),
                _fmt(1000 * i.get("mass", 0.0), 1),
                html.escape(areas),
            ]
        )
    if rows:
        out.append(
            _table(["insert", "file", "volume mm³", "mass g", "contact per part"], rows, (2, 3))
        )
    pads = [o for o in outcomes if o.get("status") != "insert"]
    if pads:
        out.append(
            _table(
                ["part", "keeps its pads because"],
                [[html.escape(o["part"]), html.escape(o.get("reason", ""))] for o in pads],
            )
        )
    pairs = sorted({i["pair"] for i in inserts})
    pics = [renders.get(f"insert:{pair}", {}).get("iso") for pair in pairs]
    if any(pics):
        out.append("<div class='renders'>")
        for pair, png in zip(pairs, pics, strict=True):
            if png:
                out.append(_img(png, f"insert pair {pair}"))
        out.append("</div>")
    return out


def _section(plan: dict, renders: dict, number: int, scenes: dict | None = None) -> list:
    """Return the HTML of one plan, as a list of fragments."""
    objective = plan.get("objective", {})
    parts = plan.get("parts", [])
    configs = plan.get("configurations", [])
    out = []
    status = plan.get("status", "?")
    note = ""
    if plan.get("interrupted"):
        note = " <span class='bad'>(interrupted: best plan found so far)</span>"
    gripped = sum(1 for p in parts if p.get("status") == "gripped")
    out.append(f"<h2 id='summary-{number}'>Summary</h2>")
    out.append(
        _table(
            [
                "parts",
                "gripped",
                "configurations",
                "total utility",
                "mean utility",
                "status",
                "gap",
            ],
            [
                [
                    len(parts),
                    gripped,
                    len(configs),
                    _fmt(objective.get("utility")),
                    _fmt(objective.get("utility", 0) / gripped if gripped else None),
                    html.escape(status) + note,
                    _fmt(objective.get("gap"), 4),
                ]
            ],
            numeric=(0, 1, 2, 3, 4),
        )
    )
    out.append(
        "<p class='legend'>Renders: <span style='background:#3c6ec8'>gripper</span>"
        "<span style='background:#a0a0a5'>modules</span><span style='background:#d22828'>"
        "fingertip</span><span style='background:#f5962a'>part</span> axes x red, y green, "
        "z blue (towards the fingertips).</p>"
    )

    out.append(f"<h2 id='configurations-{number}'>Configurations</h2>")
    by_id: dict = {p.get("configuration"): [] for p in parts}
    for p in parts:
        by_id.setdefault(p.get("configuration"), []).append(p)
    for c in configs:
        cid = c["id"]
        out.append(f"<div class='cfg' id='cfg-{number}-{html.escape(cid)}'>")
        out.append(f"<h3>{html.escape(cid)}: <code>{html.escape('-'.join(c['right']))}</code></h3>")
        pics = renders.get(cid, {})
        if pics:
            out.append("<div class='renders'>")
            for view in ("front", "iso"):
                if view in pics:
                    out.append(_img(pics[view], f"{cid} {view} view"))
            out.append("</div>")
        if scenes and cid in scenes:
            from fingerplan.report.viewer import viewer_block

            out.append(viewer_block(f"glb-{number}-{cid}", scenes[cid], f"{cid} in 3-D"))
        rows = [
            [i + 1, html.escape(r), html.escape(lft)]
            for i, (r, lft) in enumerate(zip(c["right"], c["left"], strict=True))
        ]
        out.append("<p>Modules in mounting order (base first):</p>")
        out.append(_table(["#", "right finger", "left finger"], rows, numeric=(0,)))
        if c.get("changes_from_previous") is not None:
            change = (c.get("setup") or {}).get("changeover")
            seconds = "" if not change else f", {change['time']:.1f} s of setup"
            out.append(
                f"<p class='muted'>Module changes from the previous configuration: "
                f"{c['changes_from_previous']}{seconds}</p>"
            )
        out += _inserts_section(plan, cid, renders)
        served = by_id.get(cid, [])
        score_rows = []
        for p in served:
            u = p.get("utility", {})
            s = u.get("scores", {})
            grasp = p.get("grasp", {})
            score_rows.append(
                [
                    html.escape(p["name"]),
                    _fmt(grasp.get("width"), 1),
                    _fmt(s.get("finger_length")),
                    _fmt(s.get("flexibility")),
                    _fmt(s.get("modules")),
                    _fmt(s.get("cycle_time")),
                    _fmt(s.get("projection")),
                    _fmt(s.get("grasp_quality")),
                    _fmt(grasp.get("epsilon", {}).get("lower"), 4),
                    _fmt(grasp.get("required_force"), 1),
                    _fmt(u.get("total")),
                ]
            )
        out.append(f"<p>Grips {len(served)} part(s):</p>")
        out.append(
            _table(
                [
                    "part",
                    "width mm",
                    "finger length",
                    "flexibility",
                    "modules",
                    "cycle time",
                    "projection",
                    "grasp quality",
                    "epsilon",
                    "required force N",
                    "utility",
                ],
                score_rows,
                numeric=(1, 2, 3, 4, 5, 6, 7, 8, 9, 10),
            )
        )
        out.append("</div>")

    missed = [p for p in parts if p.get("status") != "gripped"]
    out.extend(_shop_floor(plan, number))
    out.append(f"<h2 id='ungrippable-{number}'>Parts not gripped</h2>")
    if missed:
        rows = [
            [
                html.escape(p["name"]),
                html.escape(p.get("status", "")),
                html.escape(p.get("reason", "")),
                html.escape(_reasons(p.get("reasons") or {})),
            ]
            for p in missed
        ]
        out.append(_table(["part", "status", "reason", "refusals by rule"], rows))
    else:
        out.append("<p class='ok'>Every part is gripped.</p>")

    out.append(f"<h2 id='pareto-{number}'>Pareto front</h2>")
    front = (plan.get("setup_front") or {}).get("points", [])
    png = pareto_png(plan.get("pareto", []), len(configs), front)
    if png:
        out.append(_img(png, "Pareto front"))
    rows = [
        [
            p["configurations"],
            _fmt(p.get("gripped")),
            _fmt(p.get("utility")),
            html.escape(p.get("status", "")),
        ]
        for p in plan.get("pareto", [])
    ]
    out.append(
        _table(
            ["configurations (at most)", "gripped", "utility", "status"], rows, numeric=(0, 1, 2)
        )
    )
    if front:
        rows = [
            [
                _fmt(p["setup_time"], 1),
                p["gripped"],
                _fmt(p["utility"]),
                html.escape(", ".join("-".join(c) for c in p["configurations"])),
                html.escape(p["status"]) + (" (this plan)" if p.get("plan") else ""),
            ]
            for p in front
        ]
        whole = "" if plan["setup_front"].get("complete") else (
            " <span class='bad'>Cut short by the time limit: points may be missing.</span>"
        )
        out.append(
            "<p>Utility against setup time: each point the best plan whose changeovers, in "
            f"their best order, take at most that long.{whole}</p>"
        )
        out.append(
            _table(
                ["setup s", "gripped", "utility", "configurations", "status"],
                rows,
                numeric=(0, 1, 2),
            )
        )

    out.append(f"<h2 id='timings-{number}'>Timings</h2>")
    timings = plan.get("timings", {})
    out.append(
        _table(
            ["step", "seconds"],
            [[html.escape(k), _fmt(v, 3)] for k, v in timings.items()],
            numeric=(1,),
        )
    )
    solver = plan.get("solver", {})
    if solver.get("stages"):
        rows = [
            [
                html.escape(s["stage"]),
                html.escape(s["status"]),
                _fmt(s.get("objective")),
                _fmt(s.get("bound")),
                s.get("iterations", ""),
                _fmt(s.get("seconds"), 3),
            ]
            for s in solver["stages"]
        ]
        out.append(
            _table(
                ["solver stage", "status", "objective", "bound", "solves", "seconds"],
                rows,
                numeric=(2, 3, 4, 5),
            )
        )
    out.append(f"<h2 id='settings-{number}'>Settings</h2>")
    settings = json.dumps(plan.get("settings", {}), indent=2, sort_keys=True)
    out.append(f"<pre>{html.escape(settings)}</pre>")
    return out
