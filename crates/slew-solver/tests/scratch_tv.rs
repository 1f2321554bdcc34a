use slew_solver::{solve, Problem};
#[test]
fn scratch() {
    for f in std::env::var("F").unwrap().split(',') {
        let t = std::fs::read_to_string(f).unwrap();
        let p = Problem::from_toml_str(&t).unwrap();
        match solve(&p) {
            Ok(s) => println!("NEW {f} {} {}", s.arrival_time, s.switch_times.len()),
            Err(_) => println!("NEW {f} err"),
        }
    }
}
