//! Fetches weights into the cache without the CLI:
//! `cargo run -p skil-backbone-dinov2 --example fetch -- dinov2-small` (then lists the cache).

use skil_backbone_dinov2::weights;

fn main() {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "dinov2-small".into());
    let home = weights::default_home();
    match weights::fetch(&name, &home) {
        Ok(path) => println!("{name}: {}", path.display()),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
    match weights::list(&home) {
        Ok(entries) => entries.iter().for_each(|e| println!("{e}")),
        Err(e) => eprintln!("error: {e}"),
    }
}
