//! Analyse a photo and print its model: `cargo run --release -p pistex --example 01_analyze -- PHOTO`.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "testdata/gravel_skimage.png".to_owned());
    let texture = pistex::analyze_path(&path, &pistex::AnalysisParams::default())?;
    println!("{}", texture.to_json());
    eprintln!("{} numbers", texture.model().parameter_count());
    Ok(())
}
