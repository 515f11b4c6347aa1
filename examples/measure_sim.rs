//! A script's measurement through the library: a job at a site, run on a unit,
//! and the result with its bound.
//!
//!     cargo run --example measure_sim -- [LAT] [PORT]
//!
//! LAT defaults to 55.7 and PORT to the simulated unit (`sim:azimuth=30,seed=1`);
//! give `/dev/ttyUSB0` or `tcp:HOST:PORT` for a real one. CI runs it.

use gyrocompass::job::{Job, JobSpec, Until};
use gyrocompass::profile::Profile;
use gyrocompass::scheme::{Scheme, Timing};
use gyrocompass::sequencer::{measure_on, NoProgress};
use gyrocompass::site::{Latitude, Site};
use gyrocompass::solve::target::Confidence;
use gyrocompass::transport::{OpenOptions, PortAddress};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let lat: Latitude = args.next().as_deref().unwrap_or("55.7").parse()?;
    let port: PortAddress = args.next().as_deref().unwrap_or("sim:azimuth=30,seed=1").parse()?;
    // Until a p90 of 10′, with the fast timing, as `measure --target 10′` does.
    let job = Job::new(JobSpec {
        timing: Timing::fast(gyrocompass::scheme::FAST_PRELIMINARY_S),
        until: Until::Target {
            target_deg: 10.0 / 60.0,
            confidence: Confidence::P90,
            max_time_s: None,
        },
        ..JobSpec::new(Site::at(lat), Scheme::Classic, Profile::named("dup4").unwrap())
    })?;
    eprintln!(
        "plan: 2 × {:.0} s, about {:.1} min of device time (a priori p90 {:.2}′)",
        job.dwell_s(),
        job.expected_device_time_s() / 60.0,
        job.a_priori().map_or(f64::NAN, |b| b.p90_deg * 60.0)
    );
    let opts = OpenOptions { baud: 115_200, device_speed: 1.0, rs485: false };
    let name = port.to_string();
    let unit = port.at_latitude(Some(lat)).open(&opts)?;
    let m = measure_on(unit, 1, &name, job, &mut NoProgress)?;
    println!(
        "azimuth {:.4}° ± {:.4}° (p = 0.9), pitch {:.4}°, roll {:.4}°, in {:.1} min of device time",
        m.azimuth.deg,
        m.azimuth.p90_deg.unwrap_or(f64::NAN),
        m.pitch.deg,
        m.roll.deg,
        m.duration_s / 60.0
    );
    Ok(())
}
