"""kdcast_run.py on geometry-nodes scatters of a glmark2 scan (the bunny unless --mesh says
another): export, build, peak memory and the 640 x 480 preview, through the add-on as an artist's
`blender -b` run takes it.

    python bench/bench_scatter_run.py [--mesh bunny] [--counts 1 100 1000 10000] [--off 1 100]
                                      [--threads 2] [--json out.json]

Each scene is made by blender_scripts/scatter_scene.py and saved; each run is one fresh
`blender -b scene.blend -P kdcast_run.py -- --no-brute` process, whose peak resident size
(/usr/bin/time -v: Blender itself, the scene, the export and the tree) is the peak memory.
--off runs those counts again with --instancing off (the flattened tree). Prints a table and
writes JSON; nothing is asserted (docs/benchmarks.md, "Instanced scenes in Blender").
"""

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BLENDER = os.environ.get("KDCAST_BLENDER", "blender")


def blender(*args, blend=None):
    command = ["/usr/bin/time", "-v", BLENDER, "-b"] + ([blend] if blend else []) + [
        "--factory-startup", "--python-exit-code", "1"] + list(args)
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True,
                          env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    if done.returncode != 0:
        sys.exit("bench_scatter_run: failed:\n{}\n{}".format(done.stdout[-3000:], done.stderr[-3000:]))
    peak = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr).group(1)) * 1024
    return done, peak


def run(mesh, count, instancing, threads, folder):
    blend = os.path.join(folder, "scatter-{}-{}.blend".format(mesh, count))
    if not os.path.exists(blend):
        blender("-P", "blender_scripts/scatter_scene.py", "--", "--out", blend, "--count", str(count),
                "--mesh", mesh)
    out = os.path.join(folder, "run-{}-{}".format(count, instancing))
    _, peak = blender("-P", "blender_scripts/kdcast_run.py", "--", "--out", out, "--no-brute",
                      "--threads", str(threads), "--instancing", instancing, blend=blend)
    with open(os.path.join(out, "report.json"), encoding="utf-8") as handle:
        report = json.load(handle)
    return dict(mesh=mesh, instances=count, instancing=report["instancing"], shown_triangles=report["triangles"],
                unique_triangles=report.get("unique_triangles") or report["triangles"],
                export_seconds=report["export_seconds"], build_seconds=report["build_seconds"],
                tree_memory_bytes=report["memory_bytes"], peak_rss_bytes=peak,
                preview_seconds=report["render_seconds_kdtree"], threads=report["threads"])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh", default="bunny", help="a scan of bench/real_meshes.py (bunny, horse, cat, asteroid)")
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 100, 1000, 10000])
    parser.add_argument("--off", type=int, nargs="*", default=[1, 100])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for count in args.counts:
            rows.append(run(args.mesh, count, "auto", args.threads, folder))
        for count in args.off:
            rows.append(run(args.mesh, count, "off", args.threads, folder))
    print("| {} | tree | triangles shown | stored | export s | build s | tree MB | peak RSS GB "
          "| preview 640x480 s |".format(args.mesh + " instances"))
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print("| {:,} | {} | {:,} | {:,} | {:.3f} | {:.3f} | {:.1f} | {:.2f} | {:.3f} |".format(
            r["instances"], r["instancing"], r["shown_triangles"], r["unique_triangles"],
            r["export_seconds"], r["build_seconds"], r["tree_memory_bytes"] / 1e6,
            r["peak_rss_bytes"] / 1e9, r["preview_seconds"]))
    info = dict(machine=platform.platform(), cpus=os.cpu_count(), threads=args.threads, rows=rows)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(info, handle, indent=2)


if __name__ == "__main__":
    main()
