fn main() {
    for a in std::env::args().skip(1) {
        match zml::parse_file(&a) {
            Ok(n) => println!("ok {a}: {} top-level", n.children.len()),
            Err(e) => println!("ERR {e}"),
        }
    }
}
