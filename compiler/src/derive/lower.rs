//! Lowering checked-model expressions ([`hilc_lang::model::Ex`]) into the
//! expression graph.
//!
//! What becomes what:
//! - `t`, free coordinates q, their rates q̇ and measured coordinates z̄ are
//!   input slots of the data buffer;
//! - an **input parameter** (its expression refers to no other parameter,
//!   or it was overridden) is 1, 3 or 9 input slots holding its value, so a
//!   runtime can change it without recompiling; every other parameter is
//!   inlined as the lowered expression of the parameters it refers to;
//! - a driven coordinate is inlined as its value expression (of `t` and
//!   parameters) wherever it appears;
//! - `fn` calls are inlined: arguments and `let`s become the local frame of
//!   the body, which is lowered in place — once per function and lowered
//!   arguments: a call whose arguments are nodes already seen with that
//!   function returns the nodes of the first, so `f(x) + f(x)` nested 80
//!   deep lowers 80 bodies, not 2^80;
//! - a table column is a natural cubic spline over the table's first
//!   column;
//! - vectors and matrices are lowered component-wise (`Lowered`).
//!
//! Guarantees: lowering never panics on a model that satisfies the
//! invariants documented in [`hilc_lang::model`]; a violated invariant (a
//! shape mismatch, a cyclic definition) is a [`CompileError::Malformed`].
//! Queries (`position`, `force`, `length`, `reaction`, which only outputs
//! may use) take their values from `QueryValues`, installed by
//! [`crate::derive::outputs`] before it lowers the outputs; without them, or for a
//! query they have no value for, lowering is a [`CompileError::Unsupported`]. Lowering a context-free expression twice
//! returns the same nodes (it is memoised, and the graph hash-conses).

use crate::derive::derivative::TimeDerivative;
use crate::derive::geometry::{self, Mat3, Vec3};
use crate::error::CompileError;
use crate::ir::expr::{ExprId, Graph, SplineId};
use crate::ir::layout::SlotRange;
use crate::spline::Spline;
use hilc_lang::Span;
use hilc_lang::model::{
    self as m, BinOp, Builtin, CoordKind, Ex, FnId, FrameRef, Model, ParamId, Query, Shape, TableId,
};
use rustc_hash::{FxHashMap, FxHashSet};
use std::collections::HashMap;

/// A lowered value: graph nodes per component. A `Bool` node is a boolean
/// graph node or a constant (1.0 true, 0.0 false).
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) enum Lowered {
    Scalar(ExprId),
    Vector(Vec3),
    Matrix(Mat3),
    Bool(ExprId),
}

impl Lowered {
    fn shape_name(&self) -> &'static str {
        match self {
            Lowered::Scalar(_) => "a scalar",
            Lowered::Vector(_) => "a 3-vector",
            Lowered::Matrix(_) => "a 3×3 matrix",
            Lowered::Bool(_) => "a condition",
        }
    }
}

/// Where the coordinates and time live in the data buffer.
#[derive(Clone, Debug)]
pub(crate) struct StateSlots {
    pub time: u32,
    /// Slot of q_k, in free-coordinate order.
    pub q: Vec<u32>,
    /// Slot of q̇_k.
    pub qd: Vec<u32>,
    /// Slot of z̄_k, in measured-coordinate order.
    pub z: Vec<u32>,
}

/// What the queries of outputs evaluate to (see [`crate::derive::outputs`]).
#[derive(Clone, Debug, Default)]
pub(crate) struct QueryValues {
    /// Origin and rotation (body → ground) of every body, by `BodyId`, for
    /// `position(BODY, v)`.
    pub poses: Vec<(Vec3, Mat3)>,
    /// Every other query with a compiled value.
    pub values: FxHashMap<Query, Lowered>,
    /// Queries with no compiled value, with the reason.
    pub unsupported: FxHashMap<Query, String>,
}

#[derive(Copy, Clone, Debug)]
enum CoordSource {
    Input(u32),
    Driven,
}

/// The symbolic context of one compilation: the graph, the input slots and
/// the time-derivative operator `D` (see [`crate::derive::derivative`]).
pub(crate) struct Lowering<'m> {
    pub model: &'m Model,
    pub graph: Graph,
    pub state: StateSlots,
    derivative: TimeDerivative,
    /// `∂/∂t` alone (the explicit time dependence, through driven
    /// coordinates and time-dependent amounts).
    explicit_time: TimeDerivative,
    coords: Vec<CoordSource>,
    param_slots: Vec<Option<SlotRange>>,
    param_memo: Vec<Option<Lowered>>,
    driven_memo: Vec<Option<ExprId>>,
    /// Parameters and driven coordinates being lowered (cycle detection).
    in_progress: FxHashSet<(bool, u32)>,
    memo: FxHashMap<m::ExprId, Lowered>,
    /// Lowered calls by function and argument nodes. A function body sees
    /// only its arguments and parameters (no coordinates, time or queries),
    /// so its value is a function of those alone.
    calls: FxHashMap<(FnId, Vec<u32>), Lowered>,
    splines: FxHashMap<(TableId, u32), SplineId>,
    call_depth: usize,
    /// Values of queries; `None` outside outputs.
    pub queries: Option<QueryValues>,
}

/// Deepest chain of nested function calls that is inlined.
const MAX_CALL_DEPTH: usize = 256;

/// Whether each parameter is an input of the compiled code (a leaf or
/// overridden), by [`ParamId`].
pub(crate) fn input_params(model: &Model) -> Vec<bool> {
    model
        .params
        .iter()
        .map(|p| p.overridden || !refers_to_param(model, p.expr))
        .collect()
}

/// Whether the expression (through the functions it calls) mentions a
/// parameter.
fn refers_to_param(model: &Model, root: m::ExprId) -> bool {
    let mut seen_fns: FxHashSet<FnId> = FxHashSet::default();
    let mut seen: FxHashSet<m::ExprId> = FxHashSet::default();
    let mut stack = vec![root];
    let n = model.exprs.len();
    while let Some(id) = stack.pop() {
        if id.index() >= n || !seen.insert(id) {
            continue;
        }
        match model.exprs.get(id) {
            Ex::Param(_) => return true,
            Ex::Num(_) | Ex::Bool(_) | Ex::Time | Ex::Coord(_) | Ex::Local(_) | Ex::Query(_) => {}
            Ex::Vec3(c) => stack.extend(c),
            Ex::Mat3(c) => stack.extend(c),
            Ex::Neg(a) | Ex::Not(a) | Ex::PowI(a, _) | Ex::Component(a, _) => stack.push(*a),
            Ex::Bin(_, a, b) => stack.extend([*a, *b]),
            Ex::Builtin(_, args) => stack.extend(args),
            Ex::Call(f, args) => {
                stack.extend(args);
                if let Some(def) = model.fns.get(f.index())
                    && seen_fns.insert(*f)
                {
                    stack.extend(&def.lets);
                    stack.push(def.body);
                }
            }
            Ex::If(c, a, b) => stack.extend([*c, *a, *b]),
            Ex::Spline { x, .. } => stack.push(*x),
        }
    }
    false
}

impl<'m> Lowering<'m> {
    /// A context whose input parameters live at `param_slots[p]` (`None`:
    /// inlined).
    pub fn new(
        model: &'m Model,
        state: StateSlots,
        param_slots: Vec<Option<SlotRange>>,
    ) -> Lowering<'m> {
        let mut graph = Graph::new();
        let one = graph.constant(1.0);
        let mut rates: Vec<(u32, ExprId)> = vec![(state.time, one)];
        for (&q, &qd) in state.q.iter().zip(&state.qd) {
            rates.push((q, graph.input(qd)));
        }
        let (mut free, mut measured) = (0usize, 0usize);
        let coords = model
            .coords
            .iter()
            .map(|c| match c.kind {
                CoordKind::Free { .. } => {
                    free += 1;
                    CoordSource::Input(state.q.get(free - 1).copied().unwrap_or(u32::MAX))
                }
                CoordKind::Measured => {
                    measured += 1;
                    CoordSource::Input(state.z.get(measured - 1).copied().unwrap_or(u32::MAX))
                }
                CoordKind::Driven { .. } => CoordSource::Driven,
            })
            .collect();
        Lowering {
            model,
            graph,
            derivative: TimeDerivative::new(rates),
            explicit_time: TimeDerivative::new([(state.time, one)]),
            coords,
            param_memo: vec![None; model.params.len()],
            param_slots,
            driven_memo: vec![None; model.coords.len()],
            in_progress: FxHashSet::default(),
            memo: FxHashMap::default(),
            calls: FxHashMap::default(),
            splines: FxHashMap::default(),
            state,
            call_depth: 0,
            queries: None,
        }
    }

    /// `D e = Σ_k q̇_k ∂e/∂q_k + ∂e/∂t` (q̈ = 0, ż̄ = 0).
    pub fn rate(&mut self, e: ExprId) -> ExprId {
        self.derivative.apply(&mut self.graph, e)
    }

    /// `∂e/∂t` with q, q̇ and z̄ held: `D e − Σ_k q̇_k ∂e/∂q_k`.
    pub fn partial_t(&mut self, e: ExprId) -> ExprId {
        self.explicit_time.apply(&mut self.graph, e)
    }

    /// `D` of each component.
    pub fn rate_vec(&mut self, v: Vec3) -> Vec3 {
        self.derivative.apply_all(&mut self.graph, v)
    }

    /// `∂e/∂q_k` for every free coordinate k.
    pub fn partials_q(&mut self, e: ExprId) -> Vec<ExprId> {
        let slots = self.state.q.clone();
        slots.iter().map(|&s| self.graph.diff(e, s)).collect()
    }

    /// The map that puts the model in its initial pose: q → initial values
    /// (constant expressions of the parameters), z̄ → 0, t → 0.
    pub fn initial_pose(&mut self) -> Result<HashMap<u32, ExprId>, CompileError> {
        let mut map = HashMap::new();
        let zero = self.graph.constant(0.0);
        map.insert(self.state.time, zero);
        for &z in &self.state.z {
            map.insert(z, zero);
        }
        let model = self.model;
        for (k, c) in model.free_coords().into_iter().enumerate() {
            let coord = model.coord(c);
            if let CoordKind::Free { initial } = coord.kind {
                let v = self.scalar(initial)?;
                map.insert(self.state.q[k], v);
            }
        }
        Ok(map)
    }

    // ----- typed entry points ---------------------------------------------

    /// Lowers a context-free expression.
    pub fn lower(&mut self, id: m::ExprId) -> Result<Lowered, CompileError> {
        self.lower_in(id, None)
    }

    pub fn scalar(&mut self, id: m::ExprId) -> Result<ExprId, CompileError> {
        let v = self.lower(id)?;
        self.expect_scalar(v, id)
    }

    pub fn vector(&mut self, id: m::ExprId) -> Result<Vec3, CompileError> {
        match self.lower(id)? {
            Lowered::Vector(v) => Ok(v),
            other => Err(self.shape_error(id, "a 3-vector", other)),
        }
    }

    pub fn matrix(&mut self, id: m::ExprId) -> Result<Mat3, CompileError> {
        match self.lower(id)? {
            Lowered::Matrix(v) => Ok(v),
            other => Err(self.shape_error(id, "a 3×3 matrix", other)),
        }
    }

    pub fn boolean(&mut self, id: m::ExprId) -> Result<ExprId, CompileError> {
        match self.lower(id)? {
            Lowered::Bool(b) => Ok(b),
            other => Err(self.shape_error(id, "a condition", other)),
        }
    }

    /// The value of a coordinate: an input slot, or the inlined value
    /// expression of a driven coordinate.
    pub fn coord(&mut self, c: m::CoordId, span: Span) -> Result<ExprId, CompileError> {
        let Some(&source) = self.coords.get(c.index()) else {
            return Err(CompileError::malformed(
                format!("coordinate {} does not exist", c.0),
                span,
            ));
        };
        match source {
            CoordSource::Input(u32::MAX) => Err(CompileError::malformed(
                format!(
                    "coordinate `{}` has no slot",
                    self.model.coords[c.index()].name
                ),
                span,
            )),
            CoordSource::Input(slot) => Ok(self.graph.input(slot)),
            CoordSource::Driven => {
                if let Some(v) = self.driven_memo[c.index()] {
                    return Ok(v);
                }
                let coord = &self.model.coords[c.index()];
                let CoordKind::Driven { value } = coord.kind else {
                    unreachable!("CoordSource::Driven is only made for driven coordinates")
                };
                if !self.in_progress.insert((false, c.0)) {
                    return Err(CompileError::malformed(
                        format!(
                            "driven coordinate `{}` is defined in terms of itself",
                            coord.name
                        ),
                        coord.span,
                    ));
                }
                let v = self.scalar(value);
                self.in_progress.remove(&(false, c.0));
                let v = v?;
                self.driven_memo[c.index()] = Some(v);
                Ok(v)
            }
        }
    }

    /// Inlines `func(args…)`, or returns the nodes of an earlier call of
    /// `func` with the same argument nodes.
    pub fn call(
        &mut self,
        func: FnId,
        args: Vec<Lowered>,
        span: Span,
    ) -> Result<Lowered, CompileError> {
        let model = self.model;
        let Some(def) = model.fns.get(func.index()) else {
            return Err(CompileError::malformed(
                format!("function {} does not exist", func.0),
                span,
            ));
        };
        if args.len() != def.params.len() {
            return Err(CompileError::malformed(
                format!(
                    "`{}` takes {} arguments, {} given",
                    def.name,
                    def.params.len(),
                    args.len()
                ),
                span,
            ));
        }
        let key = (func, call_key(&args));
        if let Some(&v) = self.calls.get(&key) {
            return Ok(v);
        }
        if self.call_depth >= MAX_CALL_DEPTH {
            return Err(CompileError::malformed(
                format!(
                    "calls nest deeper than {MAX_CALL_DEPTH} (is `{}` recursive?)",
                    def.name
                ),
                span,
            ));
        }
        self.call_depth += 1;
        let result = (|| {
            let mut frame = args;
            for &l in &def.lets {
                let v = self.lower_in(l, Some(&frame))?;
                frame.push(v);
            }
            self.lower_in(def.body, Some(&frame))
        })();
        self.call_depth -= 1;
        if let Ok(v) = result {
            self.calls.insert(key, v);
        }
        result
    }

    // ----- the lowering proper --------------------------------------------

    fn shape_error(&self, id: m::ExprId, expected: &str, found: Lowered) -> CompileError {
        CompileError::malformed(
            format!("expected {expected}, found {}", found.shape_name()),
            self.span_of(id),
        )
    }

    fn span_of(&self, id: m::ExprId) -> Span {
        if id.index() < self.model.exprs.len() {
            self.model.exprs.span(id)
        } else {
            Span::default()
        }
    }

    fn expect_scalar(&self, v: Lowered, id: m::ExprId) -> Result<ExprId, CompileError> {
        match v {
            Lowered::Scalar(x) => Ok(x),
            other => Err(self.shape_error(id, "a scalar", other)),
        }
    }

    fn param(&mut self, p: ParamId, span: Span) -> Result<Lowered, CompileError> {
        let model = self.model;
        let Some(param) = model.params.get(p.index()) else {
            return Err(CompileError::malformed(
                format!("parameter {} does not exist", p.0),
                span,
            ));
        };
        if let Some(v) = self.param_memo[p.index()] {
            return Ok(v);
        }
        let v = if let Some(slots) = self.param_slots[p.index()] {
            let ids: Vec<ExprId> = (0..slots.len as usize)
                .map(|i| self.graph.input(slots.slot(i)))
                .collect();
            match (param.ty.shape, ids.as_slice()) {
                (Shape::Scalar, [x]) => Lowered::Scalar(*x),
                (Shape::Vec3, [a, b, c]) => Lowered::Vector([*a, *b, *c]),
                (Shape::Mat3, s) if s.len() == 9 => Lowered::Matrix(std::array::from_fn(|i| s[i])),
                // A stored condition is 1.0/0.0; make it a graph boolean.
                (Shape::Bool, [x]) => {
                    let z = self.graph.constant(0.0);
                    Lowered::Bool(self.graph.ne(*x, z))
                }
                _ => {
                    return Err(CompileError::malformed(
                        format!(
                            "parameter `{}` has {} slots for its shape",
                            param.name,
                            ids.len()
                        ),
                        param.span,
                    ));
                }
            }
        } else {
            if !self.in_progress.insert((true, p.0)) {
                return Err(CompileError::malformed(
                    format!("parameter `{}` is defined in terms of itself", param.name),
                    param.span,
                ));
            }
            let v = self.lower(param.expr);
            self.in_progress.remove(&(true, p.0));
            v?
        };
        self.param_memo[p.index()] = Some(v);
        Ok(v)
    }

    fn spline(
        &mut self,
        table: TableId,
        column: u32,
        span: Span,
    ) -> Result<SplineId, CompileError> {
        if let Some(&s) = self.splines.get(&(table, column)) {
            return Ok(s);
        }
        let model = self.model;
        let Some(t) = model.tables.get(table.index()) else {
            return Err(CompileError::malformed(
                format!("table {} does not exist", table.0),
                span,
            ));
        };
        let (Some(xs), Some(ys)) = (t.columns.first(), t.columns.get(column as usize)) else {
            return Err(CompileError::malformed(
                format!("table `{}` has no column {column}", t.name),
                span,
            ));
        };
        let spline =
            Spline::natural(&xs.values, &ys.values).map_err(|reason| CompileError::Table {
                table: t.name.clone(),
                column: ys.name.clone(),
                reason,
                span,
            })?;
        let id = self.graph.add_spline(spline);
        self.splines.insert((table, column), id);
        Ok(id)
    }

    fn lower_in(
        &mut self,
        id: m::ExprId,
        frame: Option<&[Lowered]>,
    ) -> Result<Lowered, CompileError> {
        if id.index() >= self.model.exprs.len() {
            return Err(CompileError::malformed(
                format!("expression {} does not exist", id.0),
                Span::default(),
            ));
        }
        if frame.is_none()
            && let Some(&v) = self.memo.get(&id)
        {
            return Ok(v);
        }
        let v = self.lower_node(id, frame)?;
        if frame.is_none() {
            self.memo.insert(id, v);
        }
        Ok(v)
    }

    fn sub_scalar(
        &mut self,
        id: m::ExprId,
        frame: Option<&[Lowered]>,
    ) -> Result<ExprId, CompileError> {
        let v = self.lower_in(id, frame)?;
        self.expect_scalar(v, id)
    }

    fn sub_vector(
        &mut self,
        id: m::ExprId,
        frame: Option<&[Lowered]>,
    ) -> Result<Vec3, CompileError> {
        match self.lower_in(id, frame)? {
            Lowered::Vector(v) => Ok(v),
            other => Err(self.shape_error(id, "a 3-vector", other)),
        }
    }

    fn sub_bool(
        &mut self,
        id: m::ExprId,
        frame: Option<&[Lowered]>,
    ) -> Result<ExprId, CompileError> {
        match self.lower_in(id, frame)? {
            Lowered::Bool(v) => Ok(v),
            other => Err(self.shape_error(id, "a condition", other)),
        }
    }

    fn lower_node(
        &mut self,
        id: m::ExprId,
        frame: Option<&[Lowered]>,
    ) -> Result<Lowered, CompileError> {
        let model = self.model;
        let span = model.exprs.span(id);
        let ex = model.exprs.get(id);
        Ok(match ex {
            Ex::Num(x) => Lowered::Scalar(self.graph.constant(*x)),
            Ex::Bool(b) => Lowered::Bool(self.graph.constant(if *b { 1.0 } else { 0.0 })),
            Ex::Time => Lowered::Scalar(self.graph.input(self.state.time)),
            Ex::Param(p) => self.param(*p, span)?,
            Ex::Coord(c) => Lowered::Scalar(self.coord(*c, span)?),
            Ex::Local(i) => match frame.and_then(|f| f.get(*i as usize)) {
                Some(&v) => v,
                None => {
                    return Err(CompileError::malformed(
                        format!("local {i} outside its function"),
                        span,
                    ));
                }
            },
            Ex::Vec3(c) => {
                let mut v = [ExprId(0); 3];
                for (slot, &e) in v.iter_mut().zip(c) {
                    *slot = self.sub_scalar(e, frame)?;
                }
                Lowered::Vector(v)
            }
            Ex::Mat3(c) => {
                let mut v = [ExprId(0); 9];
                for (slot, &e) in v.iter_mut().zip(c) {
                    *slot = self.sub_scalar(e, frame)?;
                }
                Lowered::Matrix(v)
            }
            Ex::Neg(a) => match self.lower_in(*a, frame)? {
                Lowered::Scalar(x) => Lowered::Scalar(self.graph.neg(x)),
                Lowered::Vector(v) => Lowered::Vector(v.map(|x| self.graph.neg(x))),
                Lowered::Matrix(v) => Lowered::Matrix(v.map(|x| self.graph.neg(x))),
                other => return Err(self.shape_error(*a, "a number", other)),
            },
            Ex::Not(a) => {
                let b = self.sub_bool(*a, frame)?;
                Lowered::Bool(self.graph.not(b))
            }
            Ex::Bin(op, a, b) => {
                let (x, y) = (self.lower_in(*a, frame)?, self.lower_in(*b, frame)?);
                self.binary(*op, x, y, span)?
            }
            Ex::PowI(a, n) => {
                let x = self.sub_scalar(*a, frame)?;
                Lowered::Scalar(self.graph.powi(x, *n))
            }
            Ex::Builtin(f, args) => {
                let mut vals = Vec::with_capacity(args.len());
                for &a in args {
                    vals.push(self.lower_in(a, frame)?);
                }
                self.builtin(*f, &vals, span)?
            }
            Ex::Call(f, args) => {
                let mut vals = Vec::with_capacity(args.len());
                for &a in args {
                    vals.push(self.lower_in(a, frame)?);
                }
                self.call(*f, vals, span)?
            }
            Ex::Component(a, i) => {
                let v = self.sub_vector(*a, frame)?;
                match v.get(*i as usize) {
                    Some(&x) => Lowered::Scalar(x),
                    None => {
                        return Err(CompileError::malformed(
                            format!("component {i} of a 3-vector"),
                            span,
                        ));
                    }
                }
            }
            Ex::If(c, a, b) => {
                let cond = self.sub_bool(*c, frame)?;
                let (x, y) = (self.lower_in(*a, frame)?, self.lower_in(*b, frame)?);
                let g = &mut self.graph;
                match (x, y) {
                    (Lowered::Scalar(x), Lowered::Scalar(y)) => {
                        Lowered::Scalar(g.select(cond, x, y))
                    }
                    (Lowered::Bool(x), Lowered::Bool(y)) => Lowered::Bool(g.select(cond, x, y)),
                    (Lowered::Vector(x), Lowered::Vector(y)) => {
                        Lowered::Vector(std::array::from_fn(|i| g.select(cond, x[i], y[i])))
                    }
                    (Lowered::Matrix(x), Lowered::Matrix(y)) => {
                        Lowered::Matrix(std::array::from_fn(|i| g.select(cond, x[i], y[i])))
                    }
                    (x, _) => return Err(self.shape_error(*b, x.shape_name(), y)),
                }
            }
            Ex::Spline { table, column, x } => {
                let s = self.spline(*table, *column, span)?;
                let x = self.sub_scalar(*x, frame)?;
                Lowered::Scalar(self.graph.spline(s, x, 0))
            }
            Ex::Query(q) => self.query(*q, frame, span)?,
        })
    }

    /// The value of a query from [`Lowering::queries`].
    fn query(
        &mut self,
        q: Query,
        frame: Option<&[Lowered]>,
        span: Span,
    ) -> Result<Lowered, CompileError> {
        let Some(values) = &self.queries else {
            return Err(CompileError::unsupported(
                "queries (`reaction`, `force`, `position`, …) outside outputs",
                span,
            ));
        };
        if let Query::Position(f, local) = q {
            let pose = match f {
                FrameRef::Ground => None,
                FrameRef::Body(b) => match values.poses.get(b.index()) {
                    Some(&p) => Some(p),
                    None => {
                        return Err(CompileError::malformed(
                            format!("body {} does not exist", b.0),
                            span,
                        ));
                    }
                },
            };
            let v = self.sub_vector(local, frame)?;
            return Ok(Lowered::Vector(match pose {
                None => v,
                Some((origin, rotation)) => {
                    let g = &mut self.graph;
                    let rv = geometry::mat_vec(g, &rotation, v);
                    geometry::add(g, origin, rv)
                }
            }));
        }
        if let Some(&v) = values.values.get(&q) {
            return Ok(v);
        }
        let why = values
            .unsupported
            .get(&q)
            .cloned()
            .unwrap_or_else(|| format!("the query {q:?} in outputs"));
        Err(CompileError::unsupported(why, span))
    }

    fn binary(
        &mut self,
        op: BinOp,
        x: Lowered,
        y: Lowered,
        span: Span,
    ) -> Result<Lowered, CompileError> {
        use Lowered::{Bool, Matrix, Scalar, Vector};
        let g = &mut self.graph;
        let mismatch = |x: Lowered, y: Lowered| {
            CompileError::malformed(
                format!("`{op:?}` of {} and {}", x.shape_name(), y.shape_name()),
                span,
            )
        };
        Ok(match op {
            BinOp::Add | BinOp::Sub => {
                let f = |g: &mut Graph, a, b| {
                    if op == BinOp::Add {
                        g.add(a, b)
                    } else {
                        g.sub(a, b)
                    }
                };
                match (x, y) {
                    (Scalar(a), Scalar(b)) => Scalar(f(g, a, b)),
                    (Vector(a), Vector(b)) => Vector(std::array::from_fn(|i| f(g, a[i], b[i]))),
                    (Matrix(a), Matrix(b)) => Matrix(std::array::from_fn(|i| f(g, a[i], b[i]))),
                    _ => return Err(mismatch(x, y)),
                }
            }
            BinOp::Mul => match (x, y) {
                (Scalar(a), Scalar(b)) => Scalar(g.mul(a, b)),
                (Scalar(s), Vector(v)) | (Vector(v), Scalar(s)) => Vector(geometry::scale(g, s, v)),
                (Scalar(s), Matrix(m)) | (Matrix(m), Scalar(s)) => {
                    Matrix(geometry::mat_scale(g, s, &m))
                }
                (Matrix(m), Vector(v)) => Vector(geometry::mat_vec(g, &m, v)),
                (Matrix(a), Matrix(b)) => Matrix(geometry::mat_mul(g, &a, &b)),
                _ => return Err(mismatch(x, y)),
            },
            BinOp::Div => match (x, y) {
                (Scalar(a), Scalar(b)) => Scalar(g.div(a, b)),
                (Vector(v), Scalar(s)) => Vector(v.map(|c| g.div(c, s))),
                (Matrix(m), Scalar(s)) => Matrix(m.map(|c| g.div(c, s))),
                _ => return Err(mismatch(x, y)),
            },
            BinOp::Pow => match (x, y) {
                (Scalar(a), Scalar(b)) => match g.as_const(b) {
                    // An integer exponent is exact as repeated multiplication.
                    Some(n) if n.fract() == 0.0 && n.abs() <= 64.0 => Scalar(g.powi(a, n as i32)),
                    _ => Scalar(g.powf(a, b)),
                },
                _ => return Err(mismatch(x, y)),
            },
            BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne => {
                let (Scalar(a), Scalar(b)) = (x, y) else {
                    return Err(mismatch(x, y));
                };
                Bool(match op {
                    BinOp::Lt => g.lt(a, b),
                    BinOp::Le => g.le(a, b),
                    BinOp::Gt => g.gt(a, b),
                    BinOp::Ge => g.ge(a, b),
                    BinOp::Eq => g.eq(a, b),
                    _ => g.ne(a, b),
                })
            }
            BinOp::And | BinOp::Or => {
                let (Bool(a), Bool(b)) = (x, y) else {
                    return Err(mismatch(x, y));
                };
                Bool(if op == BinOp::And {
                    g.and(a, b)
                } else {
                    g.or(a, b)
                })
            }
        })
    }

    fn builtin(
        &mut self,
        f: Builtin,
        args: &[Lowered],
        span: Span,
    ) -> Result<Lowered, CompileError> {
        use Lowered::{Matrix, Scalar, Vector};
        let bad = || {
            CompileError::malformed(
                format!(
                    "`{f:?}` applied to {} argument(s) of the wrong shape",
                    args.len()
                ),
                span,
            )
        };
        let g = &mut self.graph;
        Ok(match (f, args) {
            (Builtin::Sin, [Scalar(a)]) => Scalar(g.sin(*a)),
            (Builtin::Cos, [Scalar(a)]) => Scalar(g.cos(*a)),
            (Builtin::Tan, [Scalar(a)]) => Scalar(g.tan(*a)),
            (Builtin::Asin, [Scalar(a)]) => Scalar(g.asin(*a)),
            (Builtin::Acos, [Scalar(a)]) => Scalar(g.acos(*a)),
            (Builtin::Atan, [Scalar(a)]) => Scalar(g.atan(*a)),
            (Builtin::Atan2, [Scalar(y), Scalar(x)]) => Scalar(g.atan2(*y, *x)),
            (Builtin::Sqrt, [Scalar(a)]) => Scalar(g.sqrt(*a)),
            (Builtin::Exp, [Scalar(a)]) => Scalar(g.exp(*a)),
            (Builtin::Log, [Scalar(a)]) => Scalar(g.log(*a)),
            (Builtin::Abs, [Scalar(a)]) => Scalar(g.abs(*a)),
            (Builtin::Abs, [Vector(v)]) => Vector(v.map(|x| g.abs(x))),
            (Builtin::Min | Builtin::Max, [Scalar(first), rest @ ..]) if !rest.is_empty() => {
                let mut acc = *first;
                for r in rest {
                    let Scalar(x) = r else { return Err(bad()) };
                    acc = if f == Builtin::Min {
                        g.min(acc, *x)
                    } else {
                        g.max(acc, *x)
                    };
                }
                Scalar(acc)
            }
            (Builtin::Dot, [Vector(a), Vector(b)]) => Scalar(geometry::dot(g, *a, *b)),
            (Builtin::Cross, [Vector(a), Vector(b)]) => Vector(geometry::cross(g, *a, *b)),
            (Builtin::Norm, [Vector(a)]) => Scalar(geometry::norm(g, *a)),
            (Builtin::Unit, [Vector(a)]) => Vector(geometry::unit(g, *a)),
            (Builtin::RotX, [Scalar(a)]) => Matrix(geometry::elementary_rotation(g, 0, *a)),
            (Builtin::RotY, [Scalar(a)]) => Matrix(geometry::elementary_rotation(g, 1, *a)),
            (Builtin::RotZ, [Scalar(a)]) => Matrix(geometry::elementary_rotation(g, 2, *a)),
            (Builtin::AxisAngle, [Vector(axis), Scalar(a)]) => {
                let u = geometry::unit(g, *axis);
                Matrix(geometry::axis_rotation(g, u, *a))
            }
            (Builtin::Transpose, [Matrix(m)]) => Matrix(geometry::transpose(m)),
            (Builtin::Diag, [Scalar(a), Scalar(b), Scalar(c)]) => Matrix(diagonal(g, [*a, *b, *c])),
            (Builtin::Diag, [Vector(v)]) => Matrix(diagonal(g, *v)),
            _ => return Err(bad()),
        })
    }
}

/// The graph nodes of a call's arguments, each tagged with its shape.
fn call_key(args: &[Lowered]) -> Vec<u32> {
    let mut key = Vec::new();
    for a in args {
        let (tag, ids): (u32, &[ExprId]) = match a {
            Lowered::Scalar(x) => (0, std::slice::from_ref(x)),
            Lowered::Vector(v) => (1, v),
            Lowered::Matrix(m) => (2, m),
            Lowered::Bool(b) => (3, std::slice::from_ref(b)),
        };
        key.push(tag);
        key.extend(ids.iter().map(|e| e.0));
    }
    key
}

fn diagonal(g: &mut Graph, d: Vec3) -> Mat3 {
    let z = g.constant(0.0);
    [d[0], z, z, z, d[1], z, z, z, d[2]]
}
