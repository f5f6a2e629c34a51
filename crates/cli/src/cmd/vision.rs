//! `glance saliency`, `glance gist`, `glance search-array`: the visual model on
//! any image a user gives it, and the search-array experiment.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use glance_core::limits;
use glance_lab::folder::refuse_output_onto_input;
use glance_lab::inputs::load_image;
use glance_lab::search::search_arrays;
use glance_report::images::{overlay, write_image_png, write_map_png};

#[derive(Args)]
pub struct SaliencyArgs {
    /// A PNG or JPEG image.
    image: PathBuf,
    /// Write the saliency map (image size, grey) here.
    #[arg(long, value_name = "MAP.png")]
    out: Option<PathBuf>,
    /// Write the image with the map laid over it (a heat map whose opacity
    /// grows with saliency; the scene shows where nothing is salient) and the
    /// numbered fixations here.
    #[arg(long, value_name = "OUT.png")]
    overlay: Option<PathBuf>,
    /// Fixations of the winner-take-all with inhibition of return.
    #[arg(long, default_value_t = 5, value_name = "K")]
    fixations: usize,
    /// The normalisation operator N(·).
    #[arg(long, default_value = "max-local", value_parser = ["max-local", "iterative"])]
    normalization: String,
    /// Print fixations and per-channel contributions as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct GistArgs {
    /// A PNG or JPEG image.
    image: PathBuf,
    /// Print as JSON (map names and values).
    #[arg(long, conflicts_with = "csv")]
    json: bool,
    /// Print as CSV: map, row, col, value.
    #[arg(long)]
    csv: bool,
}

#[derive(Args)]
pub struct SearchArgs {
    /// Displays per (target kind, set size): 6 set sizes, so 240 per kind by default.
    #[arg(long, default_value_t = 40)]
    trials: usize,
    /// Seed of the display layouts.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also write search.csv, search.md and the plot search-slopes.png/.svg into this folder.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn saliency(args: SaliencyArgs) -> Result<()> {
    use glance_vision::saliency::{Bias, Normalization, Params, analyse};
    if let Some(p) = &args.out {
        refuse_output_onto_input("--out", p, &[&args.image])?;
    }
    if let Some(p) = &args.overlay {
        refuse_output_onto_input("--overlay", p, &[&args.image])?;
        if let Some(o) = &args.out {
            refuse_output_onto_input("--overlay", p, &[o])?;
        }
    }
    limits::at_most("--fixations", args.fixations, limits::MAX_FIXATIONS)?;
    let img = load_image(&args.image)?;
    let params = Params {
        normalization: if args.normalization == "iterative" {
            Normalization::Iterative { iterations: 5 }
        } else {
            Normalization::MaxLocal
        },
        ..Params::default()
    };
    let a = analyse(&img, &params).map_err(|e| anyhow::anyhow!("{}: {e}", args.image.display()))?;
    if let Some(note) = a.scales.note() {
        eprintln!("note: {}: {note}", args.image.display());
    }
    let s = a.saliency(&Bias::default());
    let fix = s.fixations(args.fixations);
    if let Some(p) = &args.out {
        write_map_png(&s.upsampled(), p)?;
    }
    if let Some(p) = &args.overlay {
        write_image_png(&overlay(&img, &s, &fix), p)?;
    }
    if args.json {
        let v = serde_json::json!({
            "image": args.image.display().to_string(),
            "width": img.width,
            "height": img.height,
            "saliency_level": a.scales.saliency_level,
            "map_width": s.map.width,
            "map_height": s.map.height,
            "note": a.scales.note(),
            "fixations": fix.iter().enumerate().map(|(k, f)| serde_json::json!({
                "n": k + 1, "x": f.x, "y": f.y, "value": f.value,
                "contributions": {"intensity": f.contributions[0], "colour": f.contributions[1], "orientation": f.contributions[2]},
            })).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{}: {}×{}, saliency map {}×{} (level {})",
            args.image.display(),
            img.width,
            img.height,
            s.map.width,
            s.map.height,
            a.scales.saliency_level
        );
        for (k, f) in fix.iter().enumerate() {
            println!(
                "fixation {}: ({:.0}, {:.0})  saliency {:.4}  intensity {:.0}%  colour {:.0}%  orientation {:.0}%",
                k + 1,
                f.x,
                f.y,
                f.value,
                100.0 * f.contributions[0],
                100.0 * f.contributions[1],
                100.0 * f.contributions[2]
            );
        }
        if fix.is_empty() {
            println!("no salient point: the image is flat");
        }
    }
    Ok(())
}

pub fn gist(args: GistArgs) -> Result<()> {
    use glance_vision::gist::{GRID, gist, map_names};
    use glance_vision::saliency::{Params, analyse};
    let img = load_image(&args.image)?;
    let a = analyse(&img, &Params::default())
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.image.display()))?;
    if let Some(note) = a.scales.note() {
        eprintln!("note: {}: {note}", args.image.display());
    }
    let g = gist(&a);
    let names = map_names(&a);
    if args.json {
        let v = serde_json::json!({
            "image": args.image.display().to_string(),
            "grid": GRID,
            "maps": names,
            "values": g,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else if args.csv {
        println!("map,row,col,value");
        for (i, v) in g.iter().enumerate() {
            let (m, cell) = (i / (GRID * GRID), i % (GRID * GRID));
            println!("\"{}\",{},{},{v}", names[m], cell / GRID, cell % GRID);
        }
    } else {
        println!(
            "{}: GIST, {} numbers (34 maps × 4 × 4 grid means)",
            args.image.display(),
            g.len()
        );
        for (m, name) in names.iter().enumerate() {
            let cells: Vec<String> = g[m * 16..(m + 1) * 16]
                .iter()
                .map(|v| format!("{v:.3}"))
                .collect();
            println!("{name:<28} {}", cells.join(" "));
        }
    }
    Ok(())
}

pub fn search(args: SearchArgs) -> Result<()> {
    if args.trials == 0 {
        bail!("--trials 0: give at least one display per set size");
    }
    limits::count("--trials", args.trials, limits::MAX_TRIALS)?;
    limits::seed("--seed", args.seed)?;
    let r = search_arrays(args.trials, args.seed)?;
    print!("{}", glance_report::experiments::search::markdown(&r));
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        r.write(dir)?;
        glance_report::experiments::search::write(&r, dir)?;
        println!(
            "wrote {} (search.csv, search.md, search-slopes.png)",
            dir.display()
        );
    }
    Ok(())
}
