# Renders the radio maps of a corpus planned by `ckmfly gen-corpus` with the Sionna RT ray tracer.
#
#   python render_corpus.py CORPUS_DIR [--limit N] [--deadline-s S]
#
# Needs sionna-rt 2.2.0 (PyPI) and Debian's libllvm19 (Dr.Jit's CPU backend). Works through
# CORPUS_DIR/corpus.json's jobs in order; a map whose .npy exists is skipped, so a stopped run
# resumes where it stopped. Each map is written to a temporary name and renamed, then appended to
# its split's meta.json (rewritten through a temporary file too), so a kill never leaves a
# half-written map or a meta.json naming a map that is not there. One line per map goes to
# CORPUS_DIR/render_log.jsonl with the seconds it took.
#
# Map layout, as the fixtures': float32 (cells, cells) RSS in dBm, row = y cell (row 0 south),
# column = x cell, -inf where no ray arrived.
import argparse, json, os, platform, sys, time

os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
import numpy as np
import mitsuba as mi

mi.set_variant("llvm_ad_mono_polarized")
import sionna.rt as rt
from sionna.rt import PlanarArray, RadioMapSolver, Transmitter, load_scene


def atomic_write(path, write):
    tmp = f"{path}.tmp-{os.getpid()}"
    write(tmp)
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("corpus")
    ap.add_argument("--limit", type=int, default=None, help="render at most N maps this run")
    ap.add_argument("--deadline-s", type=float, default=None, help="stop starting maps after S seconds")
    args = ap.parse_args()
    root = args.corpus
    plan = json.load(open(os.path.join(root, "corpus.json")))
    st = plan["settings"]
    cells, cell = st["cells"], st["cell_m"]
    size = cells * cell
    metas = {}
    for split in ("train", "validation", "test"):
        p = os.path.join(root, split, "meta.json")
        metas[split] = json.load(open(p)) if os.path.exists(p) else []
    done = {(m["split"], m["file"]) for ms in metas.values() for m in ms}
    cities = {c["name"]: c for c in plan["cities"]}
    solver = RadioMapSolver()
    scene, scene_name = None, None
    t_start = time.time()
    rendered = 0
    log = open(os.path.join(root, "render_log.jsonl"), "a")
    for job in plan["jobs"]:
        split = job["split"]
        out = os.path.join(root, split, job["file"])
        if (split, job["file"]) in done and os.path.exists(out):
            continue
        if args.limit is not None and rendered >= args.limit:
            break
        if args.deadline_s is not None and time.time() - t_start > args.deadline_s:
            break
        t0 = time.time()
        if scene_name != job["city"]:
            scene = load_scene(os.path.join(root, job["scene_xml"]))
            scene.frequency = st["frequency_hz"]
            arr = dict(num_rows=1, num_cols=1, vertical_spacing=0.5, horizontal_spacing=0.5, pattern="iso", polarization="V")
            scene.tx_array = PlanarArray(**arr)
            scene.rx_array = PlanarArray(**arr)
            scene_name = job["city"]
        for n in list(scene.transmitters.keys()):
            scene.remove(n)
        x, y, z = job["station"]["position_m"]
        scene.add(Transmitter(name="tx", position=[float(x), float(y), float(z)], power_dbm=float(st["power_dbm"])))
        rm = solver(scene, center=[size / 2, size / 2, float(job["alt"])], orientation=[0, 0, 0], size=[size, size],
                    cell_size=[cell, cell], samples_per_tx=int(st["samples_per_tx"]), max_depth=int(st["max_depth"]),
                    diffraction=True)
        pg = np.array(rm.path_gain.numpy())[0]
        with np.errstate(divide="ignore"):
            rss = (st["power_dbm"] + 10 * np.log10(pg)).astype(np.float32)
        assert rss.shape == (cells, cells), rss.shape
        atomic_write(out, lambda tmp: np.save(open(tmp, "wb"), rss))
        finite = rss[np.isfinite(rss)]
        city = cities[job["city"]]
        m = dict(name=job["file"][:-4], file=job["file"], split=split, scene=job["city"], city=job["city"],
                 style=city["style"], station_kind=job["station"]["kind"], alt=job["alt"], cell=cell, grid=[cells, cells],
                 tx=[float(x), float(y), float(z)], tx_local_m=[round(float(x), 3), round(float(y), 3), round(float(z), 3)],
                 power_dbm=st["power_dbm"], freq_hz=st["frequency_hz"], samples_per_tx=st["samples_per_tx"],
                 max_depth=st["max_depth"], heights_file=job["heights_file"],
                 finite_frac=float(np.isfinite(rss).mean()),
                 rss_min=float(finite.min()) if finite.size else None, rss_max=float(finite.max()) if finite.size else None)
        metas[split].append(m)
        mp = os.path.join(root, split, "meta.json")
        atomic_write(mp, lambda tmp: json.dump(metas[split], open(tmp, "w"), indent=1))
        dt = time.time() - t0
        rendered += 1
        log.write(json.dumps(dict(file=job["file"], split=split, seconds=round(dt, 2), unix_time=round(time.time())) ) + "\n")
        log.flush()
        print(f"{job['file']} {split} {dt:.1f}s finite {m['finite_frac']:.3f}", flush=True)
    versions = dict(sionna_rt=getattr(rt, "__version__", "?"), mitsuba=mi.__version__, numpy=np.__version__,
                    python=platform.python_version())
    json.dump(versions, open(os.path.join(root, "render_versions.json"), "w"), indent=1)
    print(f"rendered {rendered} maps in {time.time() - t_start:.0f} s", flush=True)


if __name__ == "__main__":
    sys.exit(main())
