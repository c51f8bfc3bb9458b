//! The checked-in C header must be exactly what build.rs generates with cbindgen.

#[test]
fn checked_in_header_is_fresh() {
    let generated = include_str!(concat!(env!("OUT_DIR"), "/voronoi_quality.h"));
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/include/voronoi_quality.h");
    let checked_in = std::fs::read_to_string(path).expect("include/voronoi_quality.h exists");
    assert!(
        generated == checked_in,
        "include/voronoi_quality.h is stale: regenerate it with `VQ_UPDATE_HEADER=1 cargo build` and commit it"
    );
}

/// The value of `#define NAME value` in the checked-in header.
fn define(header: &str, name: &str) -> String {
    let prefix = format!("#define {name} ");
    let mut found = header
        .lines()
        .filter_map(|l| l.strip_prefix(&prefix))
        .map(|v| v.trim().to_string());
    let value = found
        .next()
        .unwrap_or_else(|| panic!("include/voronoi_quality.h defines {name}"));
    assert!(found.next().is_none(), "{name} is defined once");
    value
}

#[test]
fn version_macros_match_cargo_toml() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/include/voronoi_quality.h");
    let header = std::fs::read_to_string(path).expect("include/voronoi_quality.h exists");
    // Cargo.toml itself, not only the CARGO_PKG_* variables the build script also reads.
    let manifest = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .expect("Cargo.toml exists");
    let version = manifest
        .lines()
        .find_map(|l| l.strip_prefix("version = \""))
        .and_then(|v| v.strip_suffix('"'))
        .expect("Cargo.toml has a `version = \"...\"` line");
    assert_eq!(version, env!("CARGO_PKG_VERSION"));
    let parts: Vec<&str> = version.split(['.', '-', '+']).collect();
    assert_eq!(define(&header, "VQ_VERSION_MAJOR"), parts[0]);
    assert_eq!(define(&header, "VQ_VERSION_MINOR"), parts[1]);
    assert_eq!(define(&header, "VQ_VERSION_PATCH"), parts[2]);
    assert_eq!(
        define(&header, "VQ_VERSION_STRING"),
        format!("\"{version}\"")
    );
}

/// Every name the header declares at file scope carries the `vq_` / `VQ_` prefix (C has one
/// namespace: an unprefixed `MAX_THREADS` would clash with a user's own): the macros, the
/// typedefs, the struct and enum tags, the enumerators and the functions. Comments, struct
/// fields and parameters are not at file scope and are skipped.
#[test]
fn every_public_name_is_prefixed() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/include/voronoi_quality.h");
    let header = std::fs::read_to_string(path).expect("include/voronoi_quality.h exists");
    // Drop the comments.
    let mut code = String::new();
    let mut rest = header.as_str();
    while let Some(i) = rest.find("/*") {
        code.push_str(&rest[..i]);
        rest = &rest[i + rest[i..].find("*/").expect("a closed comment") + 2..];
    }
    code.push_str(rest);
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let ok = |n: &str| n.starts_with("vq_") || n.starts_with("VQ_");
    let mut bad = Vec::new();
    let mut checked = 0;
    let mut depth = 0i32; // brace depth: 0 is file scope
    let mut in_enum = false;
    let mut in_extern = false;
    for line in code.lines() {
        let t = line.split("//").next().unwrap_or("").trim();
        // C++'s `extern "C" { ... }` around the declarations is not a scope.
        if t == "extern \"C\" {" {
            in_extern = true;
            continue;
        }
        if in_extern && depth == 0 && t == "}" {
            in_extern = false;
            continue;
        }
        if let Some(d) = t.strip_prefix("#define ") {
            let n = ident(d);
            checked += 1;
            if !ok(&n) && n != "VORONOI_QUALITY_H" {
                bad.push(n);
            }
        } else if depth == 0 && t.starts_with("typedef ") {
            // The declared name is the last identifier before `;` (or the tag for a body).
            for w in t.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')) {
                if !w.is_empty()
                    && !["typedef", "struct", "enum", "union", "const"].contains(&w)
                    && w.chars().next().unwrap().is_ascii_alphabetic()
                    && ![
                        "uint32_t", "int32_t", "uint64_t", "size_t", "double", "float", "int",
                        "char", "bool", "void", "uint8_t", "int64_t", "uint16_t",
                    ]
                    .contains(&w)
                {
                    checked += 1;
                    if !ok(w) {
                        bad.push(w.to_string());
                    }
                }
            }
            in_enum = t.contains("enum") && t.ends_with('{');
        } else if depth == 1 && in_enum && !t.is_empty() && !t.starts_with('}') {
            let n = ident(t);
            checked += 1;
            if !ok(&n) {
                bad.push(n);
            }
        } else if depth == 0 && t.contains('(') && !t.starts_with('#') {
            // A function declaration: the identifier just before the first `(`.
            let head = &t[..t.find('(').unwrap()];
            let n = head
                .rsplit(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .next()
                .unwrap_or("");
            if !n.is_empty() {
                checked += 1;
                if !ok(n) {
                    bad.push(n.to_string());
                }
            }
        }
        depth += t.matches('{').count() as i32 - t.matches('}').count() as i32;
        if depth == 0 {
            in_enum = false;
        }
    }
    eprintln!("{checked} file-scope names checked");
    assert!(
        checked > 150,
        "only {checked} names found: the scan is broken"
    );
    assert!(bad.is_empty(), "names without the vq_/VQ_ prefix: {bad:?}");
}
