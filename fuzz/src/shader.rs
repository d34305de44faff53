//! AFL++ target: `pistex_fuzz::shader`.

fn main() {
    afl::fuzz!(|data: &[u8]| pistex_fuzz::shader(data));
}
