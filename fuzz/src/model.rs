//! AFL++ target: `pistex_fuzz::model`.

fn main() {
    afl::fuzz!(|data: &[u8]| pistex_fuzz::model(data));
}
