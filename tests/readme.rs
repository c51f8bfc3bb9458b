//! The README's parameter table is generated from the code (`study::params_markdown`): this
//! test fails when it is stale; `VQ_UPDATE_README=1` rewrites it.

const BEGIN: &str = "<!-- params:begin -->\n";
const END: &str = "<!-- params:end -->";

#[test]
fn the_readme_lists_every_parameter_with_its_default() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/README.md");
    let text = std::fs::read_to_string(path).unwrap();
    let b = text.find(BEGIN).expect("README: params:begin marker") + BEGIN.len();
    let e = text.find(END).expect("README: params:end marker");
    let table = voronoi_quality::study::params_markdown();
    if text[b..e] != table {
        if std::env::var_os("VQ_UPDATE_README").is_some() {
            let new = format!("{}{table}{}", &text[..b], &text[e..]);
            std::fs::write(path, new).unwrap();
            return;
        }
        panic!(
            "README.md's parameter table is stale: run `VQ_UPDATE_README=1 cargo test --release \
             --test readme`"
        );
    }
    for k in voronoi_quality::study::PARAMS {
        assert!(text[b..e].contains(&format!("`{}`", k.name)), "{}", k.name);
    }
}
