//! Parameter requests with SCONE's naming: a prefix stack (`S00011.`, `T-S.`) and the
//! controller's own `auto_std_*` (scone-semantics.md §2.3, §4.1).

use optim::{AutoStd, Params, Request};
use zml::Node;

/// What builders hold while they create parameters.
pub(crate) struct ParCtx<'a> {
    params: &'a mut dyn Params,
    prefix: String,
    pub auto: AutoStd,
}

impl<'a> ParCtx<'a> {
    pub fn new(params: &'a mut dyn Params) -> Self {
        ParCtx {
            params,
            prefix: String::new(),
            auto: AutoStd::default(),
        }
    }

    /// Current prefix length, to restore with [`ParCtx::pop`].
    pub fn push(&mut self, part: &str) -> usize {
        let n = self.prefix.len();
        self.prefix.push_str(part);
        n
    }

    pub fn pop(&mut self, len: usize) {
        self.prefix.truncate(len);
    }

    /// Reads `auto_std_factor/offset/minimum` from `node` (inherits the current values).
    pub fn read_auto_std(&mut self, node: &Node) -> zml::Result<()> {
        if let Some(v) = node.opt_f64("auto_std_factor")? {
            self.auto.factor = v;
        }
        if let Some(v) = node.opt_f64("auto_std_offset")? {
            self.auto.offset = v;
        }
        if let Some(v) = node.opt_f64("auto_std_minimum")? {
            self.auto.minimum = v;
        }
        Ok(())
    }

    /// Runs `build` under the `auto_std_*` of `node` (read with [`ParCtx::read_auto_std`],
    /// on top of the current values), then restores the caller's values. An error reading
    /// them returns at once, as the whole build fails then.
    pub fn with_auto_std<T>(
        &mut self,
        node: &Node,
        build: impl FnOnce(&mut Self) -> zml::Result<T>,
    ) -> zml::Result<T> {
        let saved = self.auto;
        self.read_auto_std(node)?;
        let r = build(self);
        self.auto = saved;
        r
    }

    /// The value of parameter `<prefix><name>` written as `spec`; errors are located at `at`.
    /// The spec is parsed once, with this controller's auto std, and handed on typed; a
    /// compiled point ([`optim::Compiled`]) answers without it being parsed again.
    pub fn get_spec(&mut self, at: &Node, name: &str, spec: &str) -> zml::Result<f64> {
        self.request(at, name, spec, false)
    }

    /// Like [`ParCtx::get_spec`] but the parameter is fixed at its mean (a constant);
    /// it is still requested by its full name, so a caller's `Params` may supply it.
    pub fn get_fixed(&mut self, at: &Node, name: &str, spec: &str) -> zml::Result<f64> {
        self.request(at, name, spec, true)
    }

    fn request(&mut self, at: &Node, name: &str, text: &str, fixed: bool) -> zml::Result<f64> {
        let req = Request {
            prefix: &self.prefix,
            name,
            text,
            auto: self.auto,
            fixed,
        };
        if let Some(v) = self.params.compiled(&req) {
            return Ok(v);
        }
        let parsed = req.spec().map_err(|e| at.error(e))?;
        let full = format!("{}{}", self.prefix, name);
        self.params
            .get(&full, &parsed)
            .map_err(|e| at.error(format!("parameter `{full}`: {e}")))
    }

    /// Parameter `name` from the optional child `key` of `node`, else the constant `default`.
    pub fn get_opt(
        &mut self,
        node: &Node,
        key: &str,
        name: &str,
        default: f64,
    ) -> zml::Result<f64> {
        match node.get(key) {
            Some(c) => self.get_spec(c, name, c.text()?),
            None => Ok(default),
        }
    }
}

/// Keys that form lists in controller blocks; any other key is given once.
const LIST_KEYS: [&str; 6] = [
    "MuscleReflex",
    "DofReflex",
    "ConditionalMuscleReflex",
    "Reflexes",
    "ConditionalController",
    "ConditionalControllers",
];

/// Errors on any child of `node` whose key is not in `known`, and on a key given twice
/// unless it forms a list (the parser already refuses a value given twice).
pub(crate) fn check_keys(node: &Node, known: &[&str]) -> zml::Result<()> {
    for c in &node.children {
        if !known.contains(&c.key.as_str()) {
            return Err(c.error(format!(
                "unknown key in `{}` (known: {})",
                node.key,
                known.join(", ")
            )));
        }
    }
    node.check_unique(&LIST_KEYS)
}
