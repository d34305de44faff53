//! AFL++ target: `pistex_fuzz::analysis`.

fn main() {
    afl::fuzz!(|data: &[u8]| pistex_fuzz::analysis(data));
}
