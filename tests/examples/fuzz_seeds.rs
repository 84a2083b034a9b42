//! Writes the binary seeds of the cargo-fuzz targets: `cargo run -p skil-tests --example
//! fuzz_seeds -- fuzz` writes `fuzz/seeds_dataset/` (a mode byte, then `meta.json` or an
//! episode file of the tiny dataset) and `fuzz/seeds_checkpoint/` (the tiny checkpoint).

use std::path::PathBuf;

use skil_tests::fuzz::seeds;

fn main() -> std::io::Result<()> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "fuzz".into()));
    let dataset = out.join("seeds_dataset");
    std::fs::create_dir_all(&dataset)?;
    let (meta, episodes) = seeds::tiny_dataset();
    std::fs::write(dataset.join("meta.json.bin"), [&[0u8][..], &meta].concat())?;
    for (k, (name, bytes)) in episodes.iter().enumerate() {
        let mode = u8::try_from(k + 1).expect("two episodes");
        std::fs::write(
            dataset.join(format!("{name}.bin")),
            [&[mode][..], bytes].concat(),
        )?;
    }
    let checkpoint = out.join("seeds_checkpoint");
    std::fs::create_dir_all(&checkpoint)?;
    std::fs::write(
        checkpoint.join("tiny.safetensors"),
        seeds::tiny_checkpoint(),
    )?;
    println!("seeds written under {}", out.display());
    Ok(())
}
