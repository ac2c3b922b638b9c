//! `gen-corpus`: plans the ray-traced city corpus and writes its scenes and height rasters.

use std::path::PathBuf;

use ckmfly_scenes::CorpusSettings;

/// Flags of `gen-corpus`.
#[derive(clap::Args)]
pub struct GenCorpusArgs {
    /// Corpus folder (scenes/, train|validation|test/heights/, corpus.json).
    #[arg(long, default_value = "corpus/raytraced")]
    pub out: PathBuf,
    /// Replace an existing folder (its rendered maps too).
    #[arg(long, conflicts_with = "scenes_only")]
    pub force: bool,
    /// Only write the scenes of the existing corpus in --out again, from its corpus.json (the
    /// scenes are not kept in the repository; the renderer needs them to resume).
    #[arg(long)]
    pub scenes_only: bool,
    /// Number of cities (five styles in turn; split 14 : 3 : 3 by groups of five).
    #[arg(long, default_value_t = CorpusSettings::default().cities)]
    pub cities: usize,
    /// Stations per city.
    #[arg(long, default_value_t = CorpusSettings::default().stations_per_city)]
    pub stations: usize,
    /// Flight altitudes per city, drawn from 25–60 m in steps of 5 m.
    #[arg(long, default_value_t = CorpusSettings::default().altitudes_per_city)]
    pub altitudes: usize,
    /// Seed of the corpus.
    #[arg(long, default_value_t = CorpusSettings::default().seed)]
    pub seed: u64,
    /// Rays per transmitter for the renderer.
    #[arg(long, default_value_t = CorpusSettings::default().samples_per_tx)]
    pub rays: u64,
}

/// Runs `gen-corpus`.
pub fn gen_corpus(args: GenCorpusArgs) -> anyhow::Result<()> {
    if args.scenes_only {
        let t0 = std::time::Instant::now();
        let cities = ckmfly_scenes::corpus::write_scenes(&args.out)?;
        println!(
            "gen-corpus: the scenes of {cities} cities → {}/scenes ({:.1} s)",
            args.out.display(),
            t0.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    let settings = CorpusSettings {
        cities: args.cities,
        stations_per_city: args.stations,
        altitudes_per_city: args.altitudes,
        seed: args.seed,
        samples_per_tx: args.rays,
        ..CorpusSettings::default()
    };
    let t0 = std::time::Instant::now();
    let plan = ckmfly_scenes::corpus::write(&settings, &args.out, args.force)?;
    println!(
        "gen-corpus: {} cities, {} maps to render → {} ({:.1} s); render them with\n  python host-trainer/scenes/render/render_corpus.py {}",
        plan.cities.len(),
        plan.jobs.len(),
        args.out.display(),
        t0.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

/// Flags of `corpus-check`.
#[derive(clap::Args)]
pub struct CorpusCheckArgs {
    /// Corpus folder (from `gen-corpus`, rendered by `render_corpus.py`).
    #[arg(long, default_value = "corpus/raytraced")]
    pub corpus: PathBuf,
    /// Report file (default: `<corpus>/speckle.json`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One map's row of the report.
#[derive(serde::Serialize)]
struct MapCheck {
    file: String,
    split: &'static str,
    style: &'static str,
    station_kind: &'static str,
    alt_m: f64,
    /// Share of cells with a value.
    finite_fraction: f64,
    /// Share of the cells outside buildings at flight altitude that no ray reached.
    unreached_free_fraction: f64,
    despeckle: ckmfly_radio::speckle::DespeckleReport,
}

/// The corpus's speckle and reach, over every map checked.
fn summary(rows: &[MapCheck]) -> serde_json::Value {
    use ckmfly_scenes::Split;
    let n = rows.len() as f64;
    let mean = |f: &dyn Fn(&MapCheck) -> f64| rows.iter().map(f).sum::<f64>() / n;
    let max = |f: &dyn Fn(&MapCheck) -> f64| rows.iter().map(f).fold(0.0, f64::max);
    serde_json::json!({
        "maps": rows.len(),
        "per_split": Split::ALL.iter().map(|s| (s.name(), rows.iter().filter(|r| r.split == s.name()).count())).collect::<std::collections::BTreeMap<_, _>>(),
        "speckle_fraction_raw_mean": mean(&|r| r.despeckle.before.fraction()),
        "speckle_fraction_raw_max": max(&|r| r.despeckle.before.fraction()),
        "speckle_fraction_despeckled_mean": mean(&|r| r.despeckle.after.fraction()),
        "speckle_fraction_despeckled_max": max(&|r| r.despeckle.after.fraction()),
        "maps_above_0.1_percent_after": rows.iter().filter(|r| r.despeckle.after.fraction() > ckmfly_radio::speckle::TARGET_FRACTION).count(),
        "holes_raw_mean": mean(&|r| r.despeckle.before.holes as f64),
        "finite_fraction_mean": mean(&|r| r.finite_fraction),
        "unreached_free_fraction_mean": mean(&|r| r.unreached_free_fraction),
        "unreached_free_fraction_max": max(&|r| r.unreached_free_fraction),
    })
}

/// Runs `corpus-check`: the split's disjointness, every rendered map's grid and its city's
/// stations (against the city regenerated from the plan's settings), and
/// its speckle before and after de-speckling; writes the report.
pub fn corpus_check(args: CorpusCheckArgs) -> anyhow::Result<()> {
    use anyhow::Context;
    use ckmfly_radio::speckle::despeckle_map;
    use ckmfly_scenes::Split;
    let plan = ckmfly_scenes::corpus::read_plan(&args.corpus)?;
    let cells = plan.settings.cells;
    let cities: std::collections::BTreeMap<&str, &ckmfly_scenes::corpus::CityEntry> =
        plan.cities.iter().map(|c| (c.name.as_str(), c)).collect();
    let jobs: std::collections::BTreeMap<(&str, Split), &ckmfly_scenes::corpus::RenderJob> = plan
        .jobs
        .iter()
        .map(|j| (j.file.as_str(), j.split))
        .zip(&plan.jobs)
        .collect();
    let mut rows = Vec::new();
    let mut checked_cities = std::collections::BTreeSet::new();
    for split in Split::ALL {
        let dir = args.corpus.join(split.name());
        let meta_path = dir.join("meta.json");
        if !meta_path.exists() {
            continue;
        }
        let meta: Vec<serde_json::Value> = serde_json::from_slice(
            &std::fs::read(&meta_path)
                .with_context(|| format!("reading {}", meta_path.display()))?,
        )
        .with_context(|| format!("parsing {}", meta_path.display()))?;
        for m in &meta {
            let file = m["file"]
                .as_str()
                .with_context(|| format!("{}: an entry without `file`", meta_path.display()))?;
            let job = jobs.get(&(file, split)).with_context(|| {
                format!(
                    "{}: {file} is not a {} map of the corpus plan (a city leaked across splits?)",
                    meta_path.display(),
                    split.name()
                )
            })?;
            let city = cities[job.city.as_str()];
            let heights = ckmfly_scenes::raster::read_npy(&dir.join(&city.heights_file), cells)?;
            let mut map = ckmfly_radio::npy::load_rss_npy(&dir.join(file), plan.settings.cell_m)?;
            anyhow::ensure!(
                map.rows() == cells && map.cols() == cells,
                "{file}: {} × {} cells, the corpus grid is {cells} × {cells}",
                map.rows(),
                map.cols()
            );
            // The stations against the exact geometry: the city regenerated from the plan.
            if checked_cities.insert(city.name.clone()) {
                let index = plan
                    .cities
                    .iter()
                    .position(|c| c.name == city.name)
                    .with_context(|| format!("{}: not a city of the plan", city.name))?;
                ckmfly_scenes::corpus::regenerate(&plan, index)?;
            }
            let blocked: Vec<bool> = heights.iter().map(|h| *h as f64 > job.alt).collect();
            let free = blocked.iter().filter(|b| !**b).count().max(1);
            let unreached = map
                .rss_dbm
                .iter()
                .zip(&blocked)
                .filter(|(v, b)| !v.is_finite() && !**b)
                .count();
            let finite = map.rss_dbm.iter().filter(|v| v.is_finite()).count();
            let despeckle = despeckle_map(&mut map, Some(&blocked));
            rows.push(MapCheck {
                file: file.to_owned(),
                split: split.name(),
                style: city.style.name(),
                station_kind: job.station.kind.name(),
                alt_m: job.alt,
                finite_fraction: finite as f64 / (cells * cells) as f64,
                unreached_free_fraction: unreached as f64 / free as f64,
                despeckle,
            });
        }
    }
    anyhow::ensure!(
        !rows.is_empty(),
        "{}: no rendered map yet",
        args.corpus.display()
    );
    let summary = summary(&rows);
    let out = args.out.unwrap_or_else(|| args.corpus.join("speckle.json"));
    let report = serde_json::json!({ "summary": summary, "maps": rows });
    ckmfly_radio::files::write_atomic(&out, serde_json::to_string_pretty(&report)?.as_bytes())?;
    println!("{}", serde_json::to_string_pretty(&summary)?);
    println!(
        "corpus-check: {} maps checked → {}",
        rows.len(),
        out.display()
    );
    Ok(())
}
