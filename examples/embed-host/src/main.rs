//! Runs the embedded SKIL runtime inside the host world and prints the command stream.

use skil_example_embed_host::{CommandLog, Host};
use skil_runtime::{Metrics, SkilSet};

fn main() {
    let mut host = Host::new([0.8, -0.5]);
    host.run(40);
    for (tick, cmd) in host
        .world
        .resource::<CommandLog>()
        .0
        .iter()
        .enumerate()
        .step_by(5)
    {
        println!("tick {tick:3}: command [{:+.4}, {:+.4}]", cmd[0], cmd[1]);
    }
    let arm = host.arm();
    println!(
        "arm after 40 ticks: [{:+.4}, {:+.4}] rad",
        arm.q[0], arm.q[1]
    );
    let m = host.world.resource::<Metrics>();
    for set in SkilSet::ORDER {
        let s = m.set(set);
        println!(
            "{:>9}: {} ticks, mean {:.1} µs",
            set.name(),
            s.count,
            s.mean * 1e6
        );
    }
}
