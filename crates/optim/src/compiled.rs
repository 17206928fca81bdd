//! A build's parameter requests compiled once: the registration build (at load) records
//! each request in order, and every name is resolved to an index of the final space there.
//! A later build at other values ([`CompiledPoint`]) answers the k-th request from that
//! table: no spec text parsed, no name looked up, no space copied. A request that differs
//! from the recorded one (another name or text: the spec it was compiled from changed)
//! leaves the table for the by-name path of [`SearchPoint`], so the answer is the same
//! either way.

#[cfg(test)]
use crate::params::parse_spec;
use crate::params::{AutoStd, ParInfo, Params, Request, SearchPoint, Spec};

/// Where one request's value comes from, resolved against the final space.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Slot {
    /// The point's value at this index of the space.
    Value(usize),
    /// A constant that is no parameter of the space.
    Const(f64),
    /// Not resolvable (a reference to no parameter): the by-name path says why.
    None,
}

#[derive(Clone, Debug)]
struct Text {
    text: String,
    auto: AutoStd,
    fixed: bool,
}

#[derive(Clone, Debug)]
struct Entry {
    name: String,
    /// The text it was written as, when the builder asked with [`Params::compiled`].
    text: Option<Text>,
    spec: Spec,
    slot: Slot,
}

/// Records the requests of a registration build on a [`SearchPoint`] (which it
/// otherwise answers as the point does), for [`Compiler::finish`].
pub struct Compiler<'a> {
    point: &'a mut SearchPoint,
    entries: Vec<Entry>,
    pending: Option<Text>,
}

impl<'a> Compiler<'a> {
    pub fn new(point: &'a mut SearchPoint) -> Self {
        Compiler {
            point,
            entries: Vec::new(),
            pending: None,
        }
    }

    /// The requests resolved against the point's space as it is now (after the build):
    /// each as a build at a point of that space ([`SearchPoint::with_values`]) answers it.
    pub fn finish(self) -> Compiled {
        let space = self.point.infos.clone();
        let lookup = SearchPoint::with_values(space.clone(), vec![0.0; space.len()]);
        let entries = self
            .entries
            .into_iter()
            .map(|mut e| {
                e.slot = match (lookup.index_of(&e.name), &e.spec) {
                    (Some(i), _) => Slot::Value(i),
                    (None, Spec::Const(v)) => Slot::Const(*v),
                    (None, Spec::Ref(r)) => lookup.index_of(r).map_or(Slot::None, Slot::Value),
                    // Registered by the build, so in the space: unreachable, kept safe.
                    (None, Spec::Free { .. }) => Slot::None,
                };
                e
            })
            .collect();
        Compiled { space, entries }
    }
}

impl Params for Compiler<'_> {
    fn get(&mut self, name: &str, spec: &Spec) -> Result<f64, String> {
        let text = self.pending.take();
        let v = self.point.get(name, spec)?;
        self.entries.push(Entry {
            name: name.to_string(),
            text,
            spec: spec.clone(),
            slot: Slot::None,
        });
        Ok(v)
    }

    fn compiled(&mut self, req: &Request) -> Option<f64> {
        self.pending = Some(Text {
            text: req.text.to_string(),
            auto: req.auto,
            fixed: req.fixed,
        });
        None
    }
}

/// The parameter requests of a build, in order, each resolved to an index of
/// [`Compiled::space`] (or a constant) once.
#[derive(Clone, Debug, Default)]
pub struct Compiled {
    space: Vec<ParInfo>,
    entries: Vec<Entry>,
}

impl Compiled {
    /// The space the requests were resolved against.
    pub fn space(&self) -> &[ParInfo] {
        &self.space
    }

    /// Requests per build.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The point at `values` (one per parameter of the space, same order).
    pub fn at<'c>(&'c self, values: &'c [f64]) -> CompiledPoint<'c> {
        assert_eq!(self.space.len(), values.len(), "one value per parameter");
        CompiledPoint {
            compiled: self,
            values,
            next: 0,
            fallback: None,
        }
    }
}

/// [`Params`] of one build at a point of a [`Compiled`] space.
pub struct CompiledPoint<'c> {
    compiled: &'c Compiled,
    values: &'c [f64],
    next: usize,
    /// Once a request differs from the table: the point by name from then on.
    fallback: Option<SearchPoint>,
}

impl CompiledPoint<'_> {
    /// Requests answered from the table so far.
    pub fn answered(&self) -> usize {
        self.next
    }

    /// Whether every request so far came from the table.
    pub fn on_table(&self) -> bool {
        self.fallback.is_none()
    }

    fn take(&mut self, slot: Slot) -> Option<f64> {
        let v = match slot {
            Slot::Value(i) => self.values[i],
            Slot::Const(v) => v,
            Slot::None => return None,
        };
        self.next += 1;
        Some(v)
    }

    fn leave(&mut self) -> &mut SearchPoint {
        let (space, values) = (&self.compiled.space, self.values);
        self.fallback
            .get_or_insert_with(|| SearchPoint::with_values(space.clone(), values.to_vec()))
    }
}

impl Params for CompiledPoint<'_> {
    fn get(&mut self, name: &str, spec: &Spec) -> Result<f64, String> {
        if self.fallback.is_none() {
            if let Some(e) = self.compiled.entries.get(self.next) {
                if e.name == name && e.spec == *spec {
                    if let Some(v) = self.take(e.slot) {
                        return Ok(v);
                    }
                }
            }
        }
        self.leave().get(name, spec)
    }

    fn compiled(&mut self, req: &Request) -> Option<f64> {
        if self.fallback.is_some() {
            return None;
        }
        let e = self.compiled.entries.get(self.next)?;
        let t = e.text.as_ref()?;
        if t.text == req.text && t.auto == req.auto && t.fixed == req.fixed && req.is(&e.name) {
            self.take(e.slot)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A builder as neuro's: asks with the text first, parses only when not answered.
    fn ask(p: &mut dyn Params, prefix: &str, name: &str, text: &str) -> Result<f64, String> {
        let req = Request {
            prefix,
            name,
            text,
            auto: AutoStd::default(),
            fixed: false,
        };
        match p.compiled(&req) {
            Some(v) => Ok(v),
            None => p.get(&format!("{prefix}{name}"), &req.spec()?),
        }
    }

    fn build(p: &mut dyn Params, texts: &[(&str, &str)]) -> Result<Vec<f64>, String> {
        texts.iter().map(|(n, t)| ask(p, "x.", n, t)).collect()
    }

    #[test]
    fn a_compiled_point_answers_as_a_search_point_does() {
        // Shared names, a constant, a reference, and a constant whose name a later free
        // parameter registers (a build at a point of the space reads the point's value).
        let texts = [
            ("a", "~1<0,2>"),
            ("c", "0.5"),
            ("b", "~3<0,9>"),
            ("a", "~7<0,9>"),
            ("r", "x.b"),
            ("d", "4"),
            ("d", "~4<0,9>"),
        ];
        let mut sp = SearchPoint::new();
        let mut rec = Compiler::new(&mut sp);
        build(&mut rec, &texts).unwrap();
        let compiled = rec.finish();
        assert_eq!(compiled.len(), texts.len());
        let names: Vec<&str> = compiled.space().iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["x.a", "x.b", "x.d"]);
        let values = [0.25, 8.5, 6.0];
        let mut by_name = SearchPoint::with_values(compiled.space().to_vec(), values.to_vec());
        let want = build(&mut by_name, &texts).unwrap();
        assert_eq!(want, [0.25, 0.5, 8.5, 0.25, 8.5, 6.0, 6.0]);
        let mut point = compiled.at(&values);
        assert_eq!(build(&mut point, &texts).unwrap(), want);
        assert_eq!(point.answered(), texts.len());
        assert!(point.on_table());
        // Another text for `b` from the third request on: the by-name path answers it
        // and the rest (a constant where the table has a parameter is no parameter).
        let mut changed = texts;
        changed[2] = ("b", "2");
        let mut by_name = SearchPoint::with_values(compiled.space().to_vec(), values.to_vec());
        let want = build(&mut by_name, &changed).unwrap();
        let mut point = compiled.at(&values);
        assert_eq!(build(&mut point, &changed).unwrap(), want);
        assert_eq!(point.answered(), 2);
        assert!(!point.on_table());
        // A direct request (no text) is matched by its parsed spec.
        let spec = parse_spec("~1<0,2>", AutoStd::default()).unwrap();
        let mut sp = SearchPoint::new();
        let mut rec = Compiler::new(&mut sp);
        rec.get("s.offset", &spec).unwrap();
        let compiled = rec.finish();
        let mut point = compiled.at(&[1.5]);
        assert_eq!(point.get("s.offset", &spec), Ok(1.5));
        assert!(point.on_table());
    }
}
