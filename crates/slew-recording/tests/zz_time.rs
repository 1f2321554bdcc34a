#[test]
fn t() {
    let b = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../recordings/mace-demo.mcap")).unwrap();
    let t = std::time::Instant::now();
    for _ in 0..10 { let _ = slew_recording::read::Recording::from_bytes(&b).unwrap(); }
    eprintln!("per read {:?}", t.elapsed() / 10);
}
