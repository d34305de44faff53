//! Replays the committed fuzzing corpus (`fuzz/corpus/TARGET/`) through the harnesses.

use std::path::Path;

fn replay(target: &str, harness: fn(&[u8])) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("corpus directory") {
        let path = entry.expect("entry").path();
        let data = std::fs::read(&path).expect("corpus file");
        harness(&data);
        n += 1;
    }
    assert!(n >= 3, "corpus {} has only {n} inputs", dir.display());
}

#[test]
fn model_corpus() {
    replay("model", pistex_fuzz::model);
}

#[test]
fn analysis_corpus() {
    replay("analysis", pistex_fuzz::analysis);
}

#[test]
fn shader_corpus() {
    replay("shader", pistex_fuzz::shader);
}
