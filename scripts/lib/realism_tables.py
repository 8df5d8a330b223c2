"""The realism statistics of `stal3d dataset-stats --json` as Markdown table rows (scripts/sim_realism.sh)."""


def stats_table(names, stats):
    """names: {key: column title}, stats: {key: dataset-stats JSON}. Returns the table's lines."""
    lines = ["| | " + " | ".join(names.values()) + " |", "|---|" + "---|" * len(names)]
    R = {k: stats[k]["realism"] for k in names}

    def row(label, f):
        lines.append(f"| {label} | " + " | ".join(f(k) for k in names) + " |")

    row("frames", lambda k: str(R[k]["frames"]))
    row("points per frame in view", lambda k: f"{R[k]['view_points_per_frame']:.0f}")
    row("ground share", lambda k: f"{100 * R[k]['ground_share']:.1f} %")
    row("background share (neither ground nor in a box)", lambda k: f"{100 * R[k]['background_share']:.1f} %")
    row("in labelled boxes", lambda k: f"{100 * R[k]['object_share']:.2f} %")
    edges = R[next(iter(names))]["range_edges"]
    for i in range(len(edges) - 1):
        row(f"ground points / m^2, {edges[i]:.0f}-{edges[i+1]:.0f} m",
            lambda k, i=i: f"{R[k]['ground_points_per_m2'][i]:.2f}")
    for i in range(10):
        row(f"intensity {i/10:.1f}-{(i+1)/10:.1f}", lambda k, i=i: f"{100 * R[k]['intensity_share'][i]:.1f} %")

    def car_points(k):
        c = stats[k].get("classes", {}).get("Car")
        if not c:
            return "-"
        e = stats[k]["distance_edges"]
        return ", ".join(f"{e[i]:.0f}+ m: {b['mean']:.0f} (n={b['n']})"
                         for i, b in enumerate(c["points_by_distance"]) if b["n"])

    row("Car points per box by distance", car_points)
    return lines


def beams_table(names, stats):
    """Returns per firing of each beam, highest first, beside each other (the frames that carry
    "beams" in their dataset-stats JSON); a cell is "elevation deg: fraction"."""
    cols = {k: stats[k]["beams"]["by_elevation"] for k in names if "beams" in stats[k]}
    if not cols:
        return []
    lines = ["| beam (highest first) | " + " | ".join(names[k] for k in cols) + " |", "|---|" + "---|" * len(cols)]
    for b in range(max(len(v) for v in cols.values())):
        cells = [f"{v[b]['elevation_deg']:+.2f}: {v[b]['return_fraction']:.3f}" if b < len(v) else "-"
                 for v in cols.values()]
        lines.append(f"| {b} | " + " | ".join(cells) + " |")
    lines.append("| firings per revolution | " + " | ".join(
        f"{360 / stats[k]['beams']['azimuth_step_deg']:.0f}" for k in cols) + " |")
    return lines


def cones_table(names, stats, by_own=False):
    """Each beam's cone fit, highest first, beside each other: a cell is "own elevation deg / origin
    height m / rms deg" ("-" where the beam's ranges did not spread enough for a fit, or the
    statistics predate it). Highest as seen from the frame's origin, or with `by_own` by the cone's
    own elevation: beams of heads at different heights keep their order that way whatever ranges
    their returns lie at."""
    cols = {k: stats[k]["beams"]["by_elevation"] for k in names if "beams" in stats[k]}
    if not cols:
        return []
    if by_own:
        cols = {k: sorted(v, key=lambda b: -b.get("own_elevation_deg", b["elevation_deg"])) for k, v in cols.items()}
    order = "by own elevation" if by_own else "highest first"
    lines = [f"| beam ({order}) | " + " | ".join(names[k] for k in cols) + " |", "|---|" + "---|" * len(cols)]
    for b in range(max(len(v) for v in cols.values())):
        cells = [f"{v[b]['own_elevation_deg']:+.2f} / {round(v[b]['origin_height_m'], 3) + 0.0:.3f} / {v[b]['cone_rms_deg']:.3f}"
                 if b < len(v) and "origin_height_m" in v[b] else "-" for v in cols.values()]
        lines.append(f"| {b} | " + " | ".join(cells) + " |")
    return lines
