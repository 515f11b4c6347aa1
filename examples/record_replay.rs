//! A script's capture and its replay through the library: a measurement on the
//! simulated unit recorded byte for byte, the capture read back (its header, its
//! phases, its end), and the same job replayed strictly against it, which must
//! give the same azimuth to the last bit.
//!
//!     cargo run --example record_replay -- [CAPTURE]
//!
//! CAPTURE defaults to a new file in the temporary directory, removed at the end;
//! a path that exists is refused (the capture is never written over). CI runs it.

use gyrocompass::capture::Capture;
use gyrocompass::job::{Job, JobSpec, Until};
use gyrocompass::profile::Profile;
use gyrocompass::scheme::{Scheme, Timing};
use gyrocompass::sequencer::{measure_on, NoProgress};
use gyrocompass::site::{Latitude, Site};
use gyrocompass::transport::{record::Recorder, OpenOptions, PortAddress};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let given = std::env::args().nth(1).map(std::path::PathBuf::from);
    let path = given.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("record_replay-{}.capture", std::process::id()))
    });
    let opts = OpenOptions { baud: 115_200, device_speed: 1.0, rs485: false };
    let lat = Latitude::from_deg(48.5)?;
    // A short job (20-s dwells), so that the example runs in a moment.
    let job = Job::new(JobSpec {
        until: Until::Dwell { dwell_s: 20.0 },
        timing: Timing::seed(3.0),
        ..JobSpec::new(Site::at(lat), Scheme::Classic, Profile::named("dup4").unwrap())
    })?;

    // Record: the recorder is a tee between the sequencer and the unit.
    let unit =
        "sim:azimuth=250,seed=11".parse::<PortAddress>()?.at_latitude(Some(lat)).open(&opts)?;
    let prov = gyrocompass::capture::provenance("example", &[], Some(lat.deg()));
    let recorder = Recorder::create(unit, &path, false, &prov)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let first = measure_on(Box::new(recorder), 1, "sim", job.clone(), &mut NoProgress)?;

    // Read it back: what was on the wire, phase by phase.
    let cap = Capture::read(&path)?;
    println!(
        "{}: {} chunks on the wire, phases {}, end `{}`",
        path.display(),
        cap.records.len(),
        // The marks are the phases, and the unit's IDENTIFY as the recorder noted it.
        cap.marks
            .iter()
            .map(|(_, m)| m.as_str())
            .filter(|m| !m.starts_with("identify:"))
            .collect::<Vec<_>>()
            .join(" → "),
        cap.end.as_deref().unwrap_or("none")
    );

    // Replay: the host's code again, against those bytes, strictly.
    let replayed = format!("replay:{}", path.display()).parse::<PortAddress>()?.open(&opts)?;
    let again = measure_on(replayed, 1, "replay", job, &mut NoProgress)?;
    println!(
        "recorded {:.6}° ± {:.4}° (p = 0.9); replayed {:.6}°",
        first.azimuth.deg,
        first.azimuth.p90_deg.unwrap_or(f64::NAN),
        again.azimuth.deg
    );
    if given.is_none() {
        std::fs::remove_file(&path)?;
    }
    if first.azimuth.deg.to_bits() != again.azimuth.deg.to_bits() {
        return Err("the replay gave another azimuth".into());
    }
    if cap.end.as_deref() != Some("ok") {
        return Err(format!("the capture ends `{:?}`, not `ok`", cap.end).into());
    }
    Ok(())
}
