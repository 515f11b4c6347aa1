fn main() {
    eprintln!("gyrocompass: the driver is not built yet");
    std::process::exit(2);
}
