//! The `paintbake` command line: thin wrappers over the library with progress bars and
//! the exit codes of SPEC "Commands" (0 success, 1 a check failed, 2 bad input or error).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;

mod alloc;
mod args;
mod bench;
mod chart;
mod diff;
mod progress;
mod render;
mod view;
mod workflow;
use args::{Resolution, parse_memory, parse_resolution};
use clap::{Parser, Subcommand};
use paintbake::demo::DemoOptions;
use paintbake::pipeline::{JobOptions, bake_scene};
use progress::Bars;

/// Large blocks on transparent huge pages (`alloc` says why).
#[global_allocator]
static ALLOCATOR: alloc::HugePageAlloc = alloc::HugePageAlloc;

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
        /// Atlas width and height in texels (overrides atlas.resolution), or `auto`: from
        /// the paintings' pixel density, so texels hold no more than the paintings do.
        #[arg(long, value_parser = parse_resolution, value_name = "N|auto")]
        resolution: Option<Resolution>,
        /// Also write every atlas as linear EXR and sRGB PNG, plus coverage, into DIR.
        #[arg(long, value_name = "DIR")]
        exr: Option<PathBuf>,
        /// Write a JSON report (coverage, texels per painting, timings) to FILE.
        #[arg(long, value_name = "FILE")]
        report: Option<PathBuf>,
        /// Give every baked texture a Basis Universal KTX2 (UASTC, every mip level,
        /// hand-painted levels included) through KHR_texture_basisu, keeping the PNG as the
        /// fallback; with DIR also write each KTX2 there, named by material and role. Put
        /// DIR right after the flag (or use --ktx2=DIR).
        #[arg(long, value_name = "DIR", num_args = 0..=1)]
        ktx2: Option<Option<PathBuf>>,
        /// Like --ktx2, but drop the PNGs: KHR_texture_basisu becomes required, for engines
        /// that all have a Basis transcoder.
        #[arg(long)]
        ktx2_only: bool,
        /// Also give every painted material VRMC_materials_mtoon 1.0 (lit level as base,
        /// darkest as shade, toony and shift fitted to the levels), so VRM viewers show a
        /// two-tone version; the report gives the fit's error.
        #[arg(long)]
        mtoon: bool,
        /// The memory the bake may use (e.g. 8G, 512M) instead of what the machine has
        /// available; the bake is refused when its estimated peak exceeds it.
        #[arg(long, value_name = "SIZE", value_parser = parse_memory)]
        max_memory: Option<u64>,
        /// Write into --exr and --ktx2 folders that paintbake did not write, and over
        /// files in them that were changed since it did.
        #[arg(long)]
        force: bool,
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
        /// Write into a folder that `demo` did not write, and over files in it that were
        /// changed since it did.
        #[arg(long)]
        force: bool,
    },
    Diff(diff::DiffArgs),
    /// Render a baked .glb with the CPU reference renderer (the runtime shader's twin).
    ///
    /// Lights come from the file unless --light is given (then only those); with none at
    /// all, one white directional key light. The camera is --eye/--at, a painting's camera
    /// (--camera NAME), or a framing camera turned by --orbit degrees.
    Render(render::RenderArgs),
    /// Serve a local page showing a baked .glb (orbit camera, light controls, shade-value
    /// and coverage views); prints http://127.0.0.1:PORT/ when ready.
    View {
        input: PathBuf,
        /// Port on 127.0.0.1 (0 picks a free one).
        #[arg(long, default_value_t = 8737)]
        port: u16,
        /// The viewer's files (default: tools/viewer of the source tree).
        #[arg(long, value_name = "DIR")]
        viewer_dir: Option<PathBuf>,
    },
    /// Start painting a bare mesh: unwrap it once if it has no UVs, choose base-coat views
    /// and layer-1 views behind what they cannot reach, and write scene.toml with the
    /// images to paint over.
    Init(workflow::InitArgs),
    /// Write the images to paint over for every painting and shade value: grey where
    /// nothing is painted yet, the other paintings where they cover, the automatic alpha
    /// mask, and the paintable mark. Images you changed are never overwritten without
    /// --force.
    Template(workflow::TemplateArgs),
    /// Report what is still unpainted: covered area (per layer), images of the uncovered
    /// regions, the count of covering paintings per texel, and views that would cover the
    /// rest.
    Coverage(workflow::CoverageArgs),
    /// Chart bake time against accuracy over a grid of settings.
    ///
    /// Without SCENE the demo scene is written to a temporary folder and its atlases are
    /// also compared with the procedural truth (PSNR, coverage). By default the grid
    /// varies one setting at a time from the defaults at every resolution; `--full` runs
    /// every combination. Each resolution is also timed against its baseline, one
    /// occlusion ray per texel per painting through bare obvhs, in the same run.
    Bench(bench::BenchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    handle_signals();
    match run(cli) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("paintbake: error: {}", error_text(&error));
            ExitCode::from(2)
        }
    }
}

/// SIGINT (Ctrl-C) and SIGTERM end the run cleanly: every temporary file being written is
/// removed, then the process exits with 128 + the signal's number, as shells report a
/// process killed by it. Everything before the write phase lives in memory only.
fn handle_signals() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    match signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) {
        Ok(mut signals) => {
            std::thread::spawn(move || {
                if let Some(signal) = signals.forever().next() {
                    eprintln!("\npaintbake: stopped by signal {signal}; temporary files removed");
                    paintbake::io::abandon_and_exit(128 + signal);
                }
            });
        }
        Err(e) => eprintln!("paintbake: warning: cannot handle Ctrl-C cleanly ({e})"),
    }
}

/// An error with its causes, each said once: a cause whose text the message already
/// contains (an OS error inside "path: error") is not repeated.
fn error_text(error: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in error.chain() {
        let part = cause.to_string();
        if !part.is_empty() && !text.contains(&part) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&part);
        }
    }
    text
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Bake {
            scene,
            output,
            resolution,
            exr,
            report,
            ktx2,
            ktx2_only,
            mtoon,
            max_memory,
            force,
        } => {
            use paintbake::export::basisu::Ktx2Mode;
            let options = JobOptions {
                resolution: match resolution {
                    Some(Resolution::Texels(n)) => Some(n),
                    _ => None,
                },
                auto_resolution: resolution == Some(Resolution::Auto),
                exr_dir: exr,
                report,
                ktx2: match (ktx2_only, ktx2.is_some()) {
                    (true, _) => Ktx2Mode::Only,
                    (false, true) => Ktx2Mode::WithPng,
                    (false, false) => Ktx2Mode::Off,
                },
                ktx2_dir: ktx2.flatten(),
                mtoon,
                max_memory,
                force,
                refuse_empty: true,
                // Finished colour atlases are held as their PNGs' bytes, unless an output
                // asked for needs their floats (the pipeline checks).
                bake: paintbake::bake::BakeOptions {
                    compact_colour: true,
                    ..Default::default()
                },
            };
            bake_and_print(&scene, &output, &options)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Demo {
            dir,
            resolution,
            painting_size,
            force,
        } => {
            let dir = dir.unwrap_or_else(|| PathBuf::from("paintbake-demo"));
            anyhow::ensure!(
                (16..=paintbake::scene::MAX_RESOLUTION).contains(&resolution),
                "--resolution: {resolution} is outside 16..={}",
                paintbake::scene::MAX_RESOLUTION
            );
            anyhow::ensure!(
                (16..=4096).contains(&painting_size),
                "--painting-size: {painting_size} is outside 16..=4096"
            );
            let demo = DemoOptions {
                resolution,
                painting_size,
                ..Default::default()
            };
            // The demo writes only into a new folder or one it wrote itself, and never
            // over a file changed since (the folder's manifest), unless --force.
            let mut folder = paintbake::io::OwnedFolder::open(&dir, "demo", force)?;
            let output = dir.join("vase.glb");
            let report = dir.join("report.json");
            eprintln!("writing the demo scene into {}", dir.display());
            let scene = paintbake::demo::write_demo_into(&mut folder, &demo, &[&output, &report])
                .context("writing the demo scene")?;
            let options = JobOptions {
                report: Some(report.clone()),
                exr_dir: Some(dir.join("atlases")),
                force,
                refuse_empty: true,
                ..Default::default()
            };
            bake_and_print(&scene, &output, &options)?;
            folder.record_written(&[&output, &report])?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Diff(args) => diff::run(args),
        Command::Init(args) => {
            workflow::init(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Template(args) => {
            workflow::template(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Coverage(args) => {
            workflow::coverage(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Render(args) => {
            render::render(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::View {
            input,
            port,
            viewer_dir,
        } => {
            // The asset is read as render reads it, so that a broken file is refused here
            // rather than failing in the browser.
            paintbake::asset::BakedAsset::load(&input)?;
            let root = view::viewer_root(viewer_dir);
            view::serve(&input, port, &root, &|url| {
                println!("{url}");
                use std::io::Write;
                let _ = std::io::stdout().flush();
            })?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(args) => bench::run(args),
    }
}

fn bake_and_print(scene: &Path, output: &Path, options: &JobOptions) -> anyhow::Result<()> {
    let progress = Bars::new();
    let outcome = bake_scene(scene, output, options, &progress)?;
    let r = &outcome.report;
    for warning in &r.warnings {
        eprintln!("warning: {warning}");
    }
    if let Some(s) = &r.resolution_suggestion {
        println!(
            "--resolution auto: {}² (the finest painting holds {:.3} units per pixel over {:.4} units² of surface; expected atlas use {:.0}%)",
            s.resolution,
            s.pixel_size,
            s.surface_area,
            100.0 * s.utilization
        );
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
    for k in &r.ktx2 {
        println!(
            "  ktx2 {}: {} levels ({} from the chain hand-painted levels shaped), {} bytes (PNG {} bytes, RGBA8 chain {} bytes), PSNR {:.2} dB (lowest level {:.2} dB)",
            k.texture,
            k.levels,
            k.custom_levels,
            k.ktx2_bytes,
            k.png_bytes,
            k.rgba8_bytes,
            k.psnr_db,
            k.psnr_min_level_db
        );
    }
    for m in &r.mtoon {
        println!("  {m}");
    }
    Ok(())
}
