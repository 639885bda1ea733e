//! Expressions, their operators ordered by the Pratt parser: postfix
//! fields, primaries, units and call arguments.

use super::conv::Conv;
use super::{Rule, pratt};
use crate::ast::*;
use crate::source::Span;
use pest::iterators::Pair;

impl Conv {
    pub(super) fn arg(&self, a: Pair<Rule>) -> Arg {
        let mut name = None;
        let mut value = None;
        for p in a.into_inner() {
            match p.as_rule() {
                Rule::ident => name = Some(self.ident(p)),
                Rule::expr => value = Some(self.expr(p)),
                _ => {}
            }
        }
        Arg {
            name,
            value: value.expect("argument value"),
        }
    }

    pub(super) fn unit(&self, pair: Pair<Rule>) -> Unit {
        let span = self.span(&pair);
        let mut factors = Vec::new();
        let mut divide = false;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::unit_mul => divide = false,
                Rule::unit_div => divide = true,
                Rule::unit_first | Rule::unit_next => {
                    let fspan = self.span(&p);
                    let mut fi = p.into_inner();
                    let name = fi.next().expect("unit name").as_str().to_string();
                    let power = fi
                        .next()
                        .and_then(|pw| pw.into_inner().next())
                        .and_then(|i| i.as_str().parse::<i32>().ok())
                        .unwrap_or(1);
                    factors.push(UnitFactor {
                        name,
                        power,
                        divide,
                        span: fspan,
                    });
                }
                _ => {}
            }
        }
        Unit { factors, span }
    }

    pub(super) fn expr(&self, pair: Pair<Rule>) -> Expr {
        debug_assert_eq!(pair.as_rule(), Rule::expr);
        pratt()
            .map_primary(|p| self.postfixed(p))
            .map_prefix(|op, rhs| {
                let span = self.span(&op).to(rhs.span);
                let op = if op.as_rule() == Rule::neg {
                    UnaryOp::Neg
                } else {
                    UnaryOp::Not
                };
                Expr {
                    kind: ExprKind::Unary {
                        op,
                        operand: Box::new(rhs),
                    },
                    span,
                }
            })
            .map_infix(|lhs, op, rhs| {
                let span = lhs.span.to(rhs.span);
                let op = match op.as_rule() {
                    Rule::add => BinOp::Add,
                    Rule::sub => BinOp::Sub,
                    Rule::mul => BinOp::Mul,
                    Rule::div => BinOp::Div,
                    Rule::pow => BinOp::Pow,
                    Rule::lt => BinOp::Lt,
                    Rule::le => BinOp::Le,
                    Rule::gt => BinOp::Gt,
                    Rule::ge => BinOp::Ge,
                    Rule::eq => BinOp::Eq,
                    Rule::ne => BinOp::Ne,
                    Rule::and_op => BinOp::And,
                    Rule::or_op => BinOp::Or,
                    r => unreachable!("infix rule {r:?}"),
                };
                Expr {
                    kind: ExprKind::Binary {
                        op,
                        lhs: Box::new(lhs),
                        rhs: Box::new(rhs),
                    },
                    span,
                }
            })
            .parse(pair.into_inner())
    }

    pub(super) fn postfixed(&self, pair: Pair<Rule>) -> Expr {
        let mut it = pair.into_inner();
        let mut e = self.primary(it.next().expect("primary"));
        for f in it {
            let field = self.ident(f.into_inner().next().expect("field name"));
            let span = e.span.to(field.span);
            e = Expr {
                kind: ExprKind::Field {
                    base: Box::new(e),
                    field,
                },
                span,
            };
        }
        e
    }

    pub(super) fn primary(&self, p: Pair<Rule>) -> Expr {
        let mut span = self.span(&p);
        // Without its optional unit, a quantity, list or call ends at its last
        // character, not after the blanks the parser skipped looking for one.
        let (text, lo, file) = (p.as_str(), span.lo as usize, self.file);
        let closing = |close: char| {
            let end = text.rfind(close).map_or(text.len(), |i| i + 1);
            Span::new(file, lo, lo + end)
        };
        let kind = match p.as_rule() {
            Rule::quantity => {
                let mut it = p.into_inner();
                let num = it.next().expect("number");
                let text = num.as_str().to_string();
                // The grammar admits only digits, a point and an exponent; a
                // literal too large for f64 parses to infinity and is reported
                // by the checker as not finite.
                let value = text.parse::<f64>().unwrap_or(f64::INFINITY);
                let unit = it.next().map(|u| self.unit(u));
                if unit.is_none() {
                    span = self.span(&num);
                }
                ExprKind::Number { value, text, unit }
            }
            Rule::bool_lit => ExprKind::Bool(p.as_str() == "true"),
            Rule::ident => ExprKind::Name(self.ident(p)),
            Rule::paren => {
                ExprKind::Paren(Box::new(self.expr(p.into_inner().next().expect("inner"))))
            }
            Rule::list => {
                let mut items = Vec::new();
                let mut unit = None;
                for q in p.into_inner() {
                    match q.as_rule() {
                        Rule::expr => items.push(self.expr(q)),
                        Rule::unit => unit = Some(self.unit(q)),
                        _ => {}
                    }
                }
                if unit.is_none() {
                    span = closing(']');
                }
                ExprKind::List { items, unit }
            }
            Rule::call => {
                let mut it = p.into_inner();
                let func = self.ident(it.next().expect("fn"));
                let mut args = Vec::new();
                let mut unit = None;
                for q in it {
                    match q.as_rule() {
                        Rule::arg => args.push(self.arg(q)),
                        Rule::unit => unit = Some(self.unit(q)),
                        _ => {}
                    }
                }
                if unit.is_none() {
                    span = closing(')');
                }
                ExprKind::Call { func, args, unit }
            }
            Rule::if_expr => {
                let mut exprs = Vec::new();
                let mut nested = None;
                for q in p.into_inner() {
                    match q.as_rule() {
                        Rule::expr => exprs.push(self.expr(q)),
                        Rule::if_expr => nested = Some(self.primary(q)),
                        _ => {}
                    }
                }
                let mut exprs = exprs.into_iter();
                let cond = exprs.next().expect("condition");
                let then = exprs.next().expect("then");
                let otherwise = nested.or_else(|| exprs.next()).expect("else");
                ExprKind::If {
                    cond: Box::new(cond),
                    then: Box::new(then),
                    otherwise: Box::new(otherwise),
                }
            }
            Rule::postfixed => return self.postfixed(p),
            Rule::expr => return self.expr(p),
            r => unreachable!("primary rule {r:?}"),
        };
        Expr { kind, span }
    }
}
