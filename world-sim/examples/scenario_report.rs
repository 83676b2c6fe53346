//! Print each built-in scenario's duration and actuation peaks, or the error that rejects it.
//! `cargo run -p atoc-world-sim --example scenario_report`
fn main() {
    for name in atoc_world_sim::scenario::builtin::names() {
        match atoc_world_sim::Scenario::builtin(name) {
            Ok(s) => {
                let a = s.actuation();
                println!(
                    "{name:18} {:6.1} s  v_max {:.3} m/s  |ω|max {:.3} rad/s  wheel {:.2} rad/s ({:.0} % of ω_max)",
                    s.duration_s(),
                    a.max_speed_mps,
                    a.max_turn_rate_radps,
                    a.max_wheel_speed_radps,
                    100.0 * a.max_wheel_fraction
                );
            }
            Err(e) => println!("{name:18} REJECTED: {e}"),
        }
    }
}
