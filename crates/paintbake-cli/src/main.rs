//! The `paintbake` command line: thin wrappers over the library with progress bars and
//! the exit codes of SPEC "Commands" (0 success, 1 a check failed, 2 bad input or error).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use paintbake::demo::{DemoOptions, write_demo};
use paintbake::pipeline::{JobOptions, Progress, bake_scene};

/// Bakes painted lighting (Grimm & Kowalski, "Painting Lighting and Viewing Effects") into
/// texture atlases and glTF.
///
/// An artist paints an object at several shade values (dark, half-lit, lit) from several
/// views; paintbake resamples those paintings into one atlas per shade value, blends
/// them, and writes a .glb whose material carries every level in the
/// PAINTBAKE_painted_shading extension (plain viewers see the lit painting).
#[derive(Parser)]
#[command(name = "paintbake", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bake a scene file into a .glb (or .gltf + files).
    Bake {
        /// The scene file (TOML, or JSON with a .json extension).
        scene: PathBuf,
        /// Output .glb or .gltf.
        #[arg(short, long)]
        output: PathBuf,
        /// Atlas width and height in texels (overrides atlas.resolution).
        #[arg(long)]
        resolution: Option<u32>,
        /// Also write every atlas as linear EXR and sRGB PNG, plus coverage, into DIR.
        #[arg(long, value_name = "DIR")]
        exr: Option<PathBuf>,
        /// Write a JSON report (coverage, texels per painting, timings) to FILE.
        #[arg(long, value_name = "FILE")]
        report: Option<PathBuf>,
    },
    /// Write the built-in two-handled vase scene into DIR and bake it to DIR/vase.glb.
    Demo {
        /// Where to write the scene (default: ./paintbake-demo).
        dir: Option<PathBuf>,
        /// Atlas resolution of the demo scene.
        #[arg(long, default_value_t = DemoOptions::default().resolution)]
        resolution: u32,
        /// Side of the demo's square painting images.
        #[arg(long, default_value_t = DemoOptions::default().painting_size)]
        painting_size: u32,
    },
    /// Compare two atlases (PNG/EXR) or all atlases of two .glb files.
    ///
    /// Prints RMSE, PSNR, maximum and 99th-percentile error and the texels over the
    /// tolerance; exits 0 within tolerance, 1 over it, 2 on error.
    Diff {
        a: PathBuf,
        b: PathBuf,
        /// Largest per-channel difference (0..1) a texel may have.
        #[arg(long, default_value_t = 1.0 / 255.0)]
        tolerance: f64,
        /// Write the difference image(s) here (PNG; one per compared image for .glb).
        #[arg(long, value_name = "PNG")]
        difference: Option<PathBuf>,
    },
    /// Time bakes at several atlas resolutions against the raw cost of their rays.
    ///
    /// Without SCENE the demo scene is written to a temporary folder and its atlases are
    /// also compared with the procedural truth (PSNR, coverage).
    Bench {
        scene: Option<PathBuf>,
        /// Atlas resolutions to bake at.
        #[arg(long, value_delimiter = ',', default_values_t = [1024u32, 2048])]
        resolutions: Vec<u32>,
        /// Also write the figures as JSON here.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
}

/// Progress bars on a terminal, nothing otherwise.
struct Bars {
    bar: std::sync::Mutex<Option<ProgressBar>>,
}

impl Bars {
    fn new() -> Self {
        Bars {
            bar: std::sync::Mutex::new(None),
        }
    }
}

impl Progress for Bars {
    fn stage(&self, name: &str, steps: u64) {
        let bar = ProgressBar::with_draw_target(Some(steps), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("{prefix:>18} [{bar:30}] {pos}/{len} {msg}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar.set_prefix(name.to_string());
        *self.bar.lock().expect("progress lock") = Some(bar);
    }
    fn step(&self, what: &str) {
        if let Some(bar) = &*self.bar.lock().expect("progress lock") {
            bar.set_message(what.to_string());
            bar.inc(1);
        }
    }
    fn done(&self) {
        if let Some(bar) = self.bar.lock().expect("progress lock").take() {
            bar.finish_and_clear();
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("paintbake: error: {error:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Bake {
            scene,
            output,
            resolution,
            exr,
            report,
        } => {
            let options = JobOptions {
                resolution,
                exr_dir: exr,
                report,
                ..Default::default()
            };
            bake_and_print(&scene, &output, &options)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Demo {
            dir,
            resolution,
            painting_size,
        } => {
            let dir = dir.unwrap_or_else(|| PathBuf::from("paintbake-demo"));
            let demo = DemoOptions {
                resolution,
                painting_size,
                ..Default::default()
            };
            eprintln!("writing the demo scene into {}", dir.display());
            let scene = write_demo(&dir, &demo).context("writing the demo scene")?;
            let output = dir.join("vase.glb");
            let options = JobOptions {
                report: Some(dir.join("report.json")),
                exr_dir: Some(dir.join("atlases")),
                ..Default::default()
            };
            bake_and_print(&scene, &output, &options)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Diff {
            a,
            b,
            tolerance,
            difference,
        } => {
            let report = paintbake::diff::diff_files(&a, &b, tolerance)?;
            println!("{}", report.summary());
            if let Some(path) = difference {
                write_differences(&report, &path)?;
            }
            Ok(if report.passed() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Command::Bench {
            scene,
            resolutions,
            json,
        } => {
            let work = std::env::temp_dir().join(format!("paintbake-bench-{}", std::process::id()));
            let (scene, demo) = match scene {
                Some(scene) => (scene, false),
                None => {
                    eprintln!("writing the demo scene into {}", work.display());
                    (write_demo(&work, &DemoOptions::default())?, true)
                }
            };
            eprintln!(
                "benchmarking {} at {:?} on {} threads",
                scene.display(),
                resolutions,
                rayon_threads()
            );
            let runs = paintbake::bench::run(&scene, &resolutions, demo, &work)?;
            print!("{}", paintbake::bench::table(&runs));
            if let Some(path) = json {
                paintbake::io::write_atomic(&path, &serde_json::to_vec_pretty(&runs)?)?;
            }
            let _ = std::fs::remove_dir_all(&work);
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn write_differences(report: &paintbake::diff::DiffReport, path: &Path) -> anyhow::Result<()> {
    let single = report.images.len() == 1;
    for image in &report.images {
        let target = if single {
            path.to_path_buf()
        } else {
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("difference");
            let label: String = image
                .label
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            path.with_file_name(format!("{stem}_{label}.png"))
        };
        let png = paintbake::diff::difference_png(image)?;
        paintbake::io::write_atomic(&target, &png)?;
        eprintln!("wrote {}", target.display());
    }
    Ok(())
}

fn bake_and_print(scene: &Path, output: &Path, options: &JobOptions) -> anyhow::Result<()> {
    let progress = Bars::new();
    let outcome = bake_scene(scene, output, options, &progress)?;
    let r = &outcome.report;
    for warning in &r.warnings {
        eprintln!("warning: {warning}");
    }
    println!(
        "baked {} -> {} ({}² atlas, {} shade levels, coverage {:.3}%, {} rays, {:.2} s)",
        scene.display(),
        output.display(),
        r.resolution,
        r.shade_levels.len(),
        100.0 * r.bake.coverage,
        r.bake.rays_cast,
        r.timings.total
    );
    Ok(())
}
