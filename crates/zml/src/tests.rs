use super::*;
use serde::Deserialize;

fn p(s: &str) -> Result<Node> {
    parse_str(s, "test.zml")
}

#[test]
fn blocks_values_arrays_comments() {
    let n = p("# c\na = 1 // c2\nb { x = 1 y = -2.5e+01 z = 3 }\n/* multi\nline */ c [ { body = p } 7 ]\nd: 'q x'\n")
        .unwrap();
    assert_eq!(n.f64("a").unwrap(), 1.0);
    assert_eq!(n.req("b").unwrap().as_vec3().unwrap(), [1.0, -25.0, 3.0]);
    let c = n.req("c").unwrap();
    assert!(c.is_array);
    assert_eq!(c.children.len(), 2);
    assert_eq!(c.children[0].str("body").unwrap(), "p");
    assert_eq!(c.children[1].as_f64().unwrap(), 7.0);
    assert_eq!(c.loc.line, 5);
    assert_eq!(n.str("d").unwrap(), "q x");
}

#[test]
fn ranges_and_param_tokens() {
    let n = p("limits { z = -120..-5 } KL = ~1.1<-10,10> L0 = 1.0~0.01<0,2>").unwrap();
    assert_eq!(
        n.req("limits")
            .unwrap()
            .req("z")
            .unwrap()
            .as_range()
            .unwrap(),
        (-120.0, -5.0)
    );
    assert_eq!(n.str("KL").unwrap(), "~1.1<-10,10>");
    assert_eq!(n.str("L0").unwrap(), "1.0~0.01<0,2>");
}

#[test]
fn variables_scoped_and_inline() {
    let n = p("$d = 0.035\n$blk = { k = 2 }\na = $d\nb { c = \"x${d}y\" e = $blk }\n").unwrap();
    assert_eq!(n.f64("a").unwrap(), 0.035);
    assert_eq!(n.req("b").unwrap().str("c").unwrap(), "x0.035y");
    assert_eq!(n.req("b").unwrap().req("e").unwrap().f64("k").unwrap(), 2.0);
    assert!(n.get("$d").is_none());
    // Out of scope after the block closes.
    let e = p("b { $v = 1 } c = $v").unwrap_err();
    assert!(e.msg.contains("undefined variable `$v`"), "{e}");
    assert_eq!(e.loc.unwrap().line, 1);
}

#[test]
fn value_with_block() {
    let n = p("k = v { a = 1 }").unwrap();
    let k = n.req("k").unwrap();
    assert_eq!(k.text().unwrap(), "v");
    assert_eq!(k.f64("a").unwrap(), 1.0);
}

#[test]
fn errors_name_line_and_field() {
    let cases: &[(&str, u32, &str)] = &[
        ("a {\n b = 1\n", 1, "never closed"),
        ("a = 1\n}\n", 2, "unexpected `}`"),
        ("a = 1\nb\n", 2, "expected `=`"),
        ("/* x\n", 1, "unterminated `/*`"),
        ("a = \"x\n", 1, "unterminated quoted"),
        ("x = 1\n= 2", 2, "without a key"),
        ("a = ", 1, "expected a value"),
    ];
    for (src, line, msg) in cases {
        let e = p(src).unwrap_err();
        assert_eq!(e.loc.as_ref().unwrap().line, *line, "{src:?}: {e}");
        assert!(e.msg.contains(msg), "{src:?}: {e}");
        assert!(e.to_string().starts_with("test.zml:"), "{e}");
    }
    let n = p("a = 1\nb = nan\nc = 1e999\n").unwrap();
    let e = n.f64("b").unwrap_err();
    assert_eq!((e.loc.unwrap().line, e.field.as_deref()), (2, Some("b")));
    assert!(n.f64("c").is_err());
    let e = n.f64("zz").unwrap_err();
    assert_eq!(e.field.as_deref(), Some("zz"));
}

#[test]
fn includes_resolve_relative() {
    let dir = std::env::temp_dir().join(format!("zml-inc-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(dir.join("sub/inc.zml"), "m { w = 3 }\n<< inner.zml >>\n").unwrap();
    std::fs::write(dir.join("sub/inner.zml"), "q = 4\n").unwrap();
    std::fs::write(dir.join("main.zml"), "top {\n << sub/inc.zml >>\n}\n").unwrap();
    let n = parse_file(dir.join("main.zml")).unwrap();
    let top = n.req("top").unwrap();
    assert_eq!(top.req("m").unwrap().f64("w").unwrap(), 3.0);
    assert_eq!(top.f64("q").unwrap(), 4.0);
    assert!(top.req("m").unwrap().loc.file.ends_with("sub/inc.zml"));
    std::fs::write(dir.join("bad.zml"), "a = 1\n<< missing.zml >>\n").unwrap();
    let e = parse_file(dir.join("bad.zml")).unwrap_err();
    assert_eq!(e.loc.unwrap().line, 2);
    std::fs::write(dir.join("cyc.zml"), "<< cyc.zml >>\n").unwrap();
    assert!(parse_file(dir.join("cyc.zml"))
        .unwrap_err()
        .msg
        .contains("too deep"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn writer_round_trips() {
    let src = "a = 1\nb { x = 1 y = 2 }\nc [ { body = p pos { x = 1 } } 3 ]\nd = \"two words\"\nk = v { z = 1 }\n";
    let n = p(src).unwrap();
    let m = p(&n.to_zml()).unwrap();
    let strip = |n: &Node| n.to_zml();
    assert_eq!(strip(&n), strip(&m));
    assert_eq!(m.str("d").unwrap(), "two words");
}

#[derive(Deserialize, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
struct Reflex {
    target: String,
    #[serde(default)]
    delay: f64,
}

#[derive(Deserialize, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
struct Cfg {
    max_duration: f64,
    #[serde(default)]
    symmetric: bool,
    #[serde(rename = "MuscleReflex", default)]
    reflexes: Vec<Reflex>,
    states: Vec<String>,
    opt: Option<u32>,
    arr: Vec<f64>,
}

#[test]
fn serde_structs_seqs_and_errors() {
    let n = p("max_duration = 20 symmetric = 1 states = \"A B C\" arr [1 2 3]\nMuscleReflex { target = a }\nMuscleReflex { target = b delay = 0.01 }\n")
        .unwrap();
    let c: Cfg = from_node(&n).unwrap();
    assert_eq!(c.max_duration, 20.0);
    assert!(c.symmetric);
    assert_eq!(c.states, ["A", "B", "C"]);
    assert_eq!(c.reflexes.len(), 2);
    assert_eq!(c.reflexes[1].delay, 0.01);
    assert_eq!(c.opt, None);
    assert_eq!(c.arr, [1.0, 2.0, 3.0]);

    let n = p("max_duration = 20 states = A arr [1]\nbogus = 3\n").unwrap();
    let e = from_node::<Cfg>(&n).unwrap_err();
    assert!(e.msg.contains("unknown field `bogus`"), "{e}");
    assert_eq!(e.loc.unwrap().line, 2);

    let n = p("max_duration = x states = A arr [1]").unwrap();
    let e = from_node::<Cfg>(&n).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("max_duration"));

    let n = p("states = A arr [1]\nMuscleReflex { delay = 1 }\n").unwrap();
    let e = from_node::<Cfg>(&n).unwrap_err();
    assert!(
        e.to_string().contains("max_duration") || e.to_string().contains("target"),
        "{e}"
    );
}
