//! NI scaling: from the numbers in the file to volts or engineering units.
//!
//! NI-DAQmx (and LabVIEW's "scaled" logging) stores raw ADC codes and
//! describes the conversion in properties: `NI_Number_Of_Scales`, then for
//! each scale `n` `NI_Scale[n]_Scale_Type` and its parameters. A scale takes
//! its input from another scale (`…_Input_Source`) or from the raw data
//! (`0xFFFFFFFF`); a scale with no `Scale_Type` is a DAQmx scaler's samples
//! (scale id `n`). The channel's values are the last scale's output. The
//! properties are looked for on the channel, then its group, then the file,
//! and ignored when `NI_Scaling_Status` is `scaled` (already applied).
//!
//! Linear, polynomial, add, subtract and pass-through (`AdvancedAPI`)
//! scales are applied. Other scale types (RTD, thermocouple, strain, table,
//! thermistor) are not: the channel then reads unscaled, with a warning.

use super::meta::RAW_SOURCE;
use super::types::Value;

/// One scale of a channel's scaling chain.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Scale {
    /// The samples of DAQmx scaler `scale_id`.
    Daqmx { scale_id: u32 },
    /// `slope · x + intercept`.
    Linear { slope: f64, intercept: f64, input: u32 },
    /// `Σ cᵢ xⁱ`.
    Polynomial { coefficients: Vec<f64>, input: u32 },
    /// `left + right`.
    Add { left: u32, right: u32 },
    /// `right − left` (NI's order).
    Subtract { left: u32, right: u32 },
    /// The input unchanged.
    PassThrough { input: u32 },
}

/// A channel's scaling: the scales, the last one giving the values.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Scaling {
    pub(crate) scales: Vec<Scale>,
}

/// The outcome of reading a channel's scaling properties.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Found {
    /// No scaling: values read as stored.
    None,
    /// A scaling the reader applies.
    Some(Scaling),
    /// A scaling the reader cannot apply (why); values read unscaled.
    Unsupported(String),
}

fn get<'a>(props: &'a [(String, Value)], name: &str) -> Option<&'a Value> {
    props.iter().find(|(n, _)| n == name).map(|(_, v)| v)
}

/// Why a channel's scaling cannot be applied (said in the import's warning).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
enum Unsupported {
    /// A property the scale needs is missing or not a number.
    #[error("property {name} is missing or not a number")]
    NotANumber { name: String },
    /// The polynomial's size is not a number.
    #[error("Polynomial_Coefficients_Size is not a number")]
    SizeNotANumber,
    /// The polynomial claims more coefficients than the properties hold.
    #[error("scale {scale} claims {size} polynomial coefficients")]
    TooManyCoefficients { scale: usize, size: usize },
    /// A scale of a type the reader does not apply.
    #[error("scale {scale} is of type {kind:?}, which this reader does not apply")]
    UnknownType { scale: usize, kind: String },
    /// The scales' inputs form a cycle.
    #[error("scale {scale} depends on itself")]
    Cycle { scale: usize },
    /// A scale takes its input from a scale that is not there.
    #[error("scale {scale} takes its input from scale {input}, which does not exist")]
    NoInput { scale: usize, input: usize },
}

fn num(props: &[(String, Value)], name: &str) -> Result<f64, Unsupported> {
    get(props, name).and_then(Value::as_f64).ok_or_else(|| Unsupported::NotANumber { name: name.to_owned() })
}

fn source(props: &[(String, Value)], name: &str) -> u32 {
    match get(props, name) {
        Some(Value::Int(v)) => u32::try_from(*v).unwrap_or(RAW_SOURCE),
        Some(Value::UInt(v)) => u32::try_from(*v).unwrap_or(RAW_SOURCE),
        Some(Value::Float(v)) if *v >= 0.0 && *v < f64::from(u32::MAX) => *v as u32,
        _ => RAW_SOURCE,
    }
}

/// The scaling of a channel, looked for on the channel, its group, then the file.
pub(crate) fn find(levels: &[&[(String, Value)]]) -> Found {
    for props in levels {
        match from_properties(props) {
            Found::None => continue,
            found => return found,
        }
    }
    Found::None
}

fn number_of_scales(props: &[(String, Value)]) -> Option<usize> {
    if let Some(v) = get(props, "NI_Number_Of_Scales") {
        return v.as_f64().map(|n| n.max(0.0) as usize);
    }
    props
        .iter()
        .filter_map(|(n, _)| n.strip_prefix("NI_Scale[")?.strip_suffix("]_Scale_Type")?.parse::<usize>().ok())
        .max()
        .map(|m| m + 1)
}

fn from_properties(props: &[(String, Value)]) -> Found {
    let n = match number_of_scales(props) {
        None | Some(0) => return Found::None,
        Some(n) => n,
    };
    if get(props, "NI_Scaling_Status").and_then(Value::as_str) == Some("scaled") {
        return Found::None;
    }
    // No file holds more scales than it has properties.
    if n > props.len() + 1 {
        return Found::Unsupported(format!("NI_Number_Of_Scales is {n}, more than the properties describe"));
    }
    let mut scales = Vec::with_capacity(n);
    for i in 0..n {
        let p = |s: &str| format!("NI_Scale[{i}]_{s}");
        let scale = match get(props, &p("Scale_Type")).map(|v| v.as_str().unwrap_or("?")) {
            None => Ok(Scale::Daqmx { scale_id: i as u32 }),
            Some("Linear") => (|| {
                Ok(Scale::Linear {
                    slope: num(props, &p("Linear_Slope"))?,
                    intercept: num(props, &p("Linear_Y_Intercept"))?,
                    input: source(props, &p("Linear_Input_Source")),
                })
            })(),
            Some("Polynomial") => (|| {
                let size = match get(props, &p("Polynomial_Coefficients_Size")) {
                    Some(v) => v.as_f64().ok_or(Unsupported::SizeNotANumber)? as usize,
                    None => 4,
                };
                if size > props.len() {
                    return Err(Unsupported::TooManyCoefficients { scale: i, size });
                }
                let coefficients = (0..size)
                    .map(|k| num(props, &p(&format!("Polynomial_Coefficients[{k}]"))))
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(Scale::Polynomial { coefficients, input: source(props, &p("Polynomial_Input_Source")) })
            })(),
            Some("Add") => Ok(Scale::Add {
                left: source(props, &p("Add_Left_Operand_Input_Source")),
                right: source(props, &p("Add_Right_Operand_Input_Source")),
            }),
            Some("Subtract") => Ok(Scale::Subtract {
                left: source(props, &p("Subtract_Left_Operand_Input_Source")),
                right: source(props, &p("Subtract_Right_Operand_Input_Source")),
            }),
            Some("AdvancedAPI") => {
                Ok(Scale::PassThrough { input: source(props, &p("AdvancedAPI_Input_Source")) })
            }
            Some(other) => Err(Unsupported::UnknownType { scale: i, kind: other.to_owned() }),
        };
        match scale {
            Ok(s) => scales.push(s),
            Err(why) => return Found::Unsupported(why.to_string()),
        }
    }
    let scaling = Scaling { scales };
    if let Err(why) = scaling.check() {
        return Found::Unsupported(why.to_string());
    }
    Found::Some(scaling)
}

impl Scaling {
    /// Every input names the raw data or an earlier-evaluable scale, with no cycle.
    fn check(&self) -> Result<(), Unsupported> {
        let n = self.scales.len();
        // 0 = unvisited, 1 = in progress, 2 = done
        let mut state = vec![0u8; n];
        let mut stack = vec![(n - 1, false)];
        while let Some((i, expanded)) = stack.pop() {
            if expanded {
                state[i] = 2;
                continue;
            }
            match state[i] {
                2 => continue,
                1 => return Err(Unsupported::Cycle { scale: i }),
                _ => {}
            }
            state[i] = 1;
            stack.push((i, true));
            for input in self.inputs(i) {
                if input == RAW_SOURCE {
                    continue;
                }
                let j = input as usize;
                if j >= n {
                    return Err(Unsupported::NoInput { scale: i, input: j });
                }
                if state[j] == 1 {
                    return Err(Unsupported::Cycle { scale: i });
                }
                stack.push((j, false));
            }
        }
        Ok(())
    }

    fn inputs(&self, i: usize) -> Vec<u32> {
        match &self.scales[i] {
            Scale::Daqmx { .. } => vec![],
            Scale::Linear { input, .. } | Scale::Polynomial { input, .. } | Scale::PassThrough { input } => {
                vec![*input]
            }
            Scale::Add { left, right } | Scale::Subtract { left, right } => vec![*left, *right],
        }
    }

    /// The raw sources (plain raw data, DAQmx scale ids) the last scale needs.
    pub(crate) fn sources(&self) -> Vec<u32> {
        let mut out = Vec::new();
        let mut stack = vec![(self.scales.len() - 1) as u32];
        let mut seen = vec![false; self.scales.len()];
        while let Some(i) = stack.pop() {
            if i == RAW_SOURCE {
                if !out.contains(&RAW_SOURCE) {
                    out.push(RAW_SOURCE);
                }
                continue;
            }
            let i = i as usize;
            if std::mem::replace(&mut seen[i], true) {
                continue;
            }
            if let Scale::Daqmx { scale_id } = self.scales[i] {
                if !out.contains(&scale_id) {
                    out.push(scale_id);
                }
            } else {
                stack.extend(self.inputs(i));
            }
        }
        out
    }

    /// Applies the chain to one chunk; `raw(id)` gives a source's values.
    pub(crate) fn apply(&self, raw: &dyn Fn(u32) -> Vec<f64>) -> Vec<f64> {
        self.eval((self.scales.len() - 1) as u32, raw)
    }

    fn eval(&self, i: u32, raw: &dyn Fn(u32) -> Vec<f64>) -> Vec<f64> {
        if i == RAW_SOURCE {
            return raw(RAW_SOURCE);
        }
        match &self.scales[i as usize] {
            Scale::Daqmx { scale_id } => raw(*scale_id),
            Scale::Linear { slope, intercept, input } => {
                let mut v = self.eval(*input, raw);
                v.iter_mut().for_each(|x| *x = *x * slope + intercept);
                v
            }
            Scale::Polynomial { coefficients, input } => {
                let mut v = self.eval(*input, raw);
                v.iter_mut().for_each(|x| *x = coefficients.iter().rev().fold(0.0, |acc, c| acc * *x + c));
                v
            }
            Scale::PassThrough { input } => self.eval(*input, raw),
            Scale::Add { left, right } => {
                let (l, r) = (self.eval(*left, raw), self.eval(*right, raw));
                l.iter().zip(&r).map(|(a, b)| a + b).collect()
            }
            Scale::Subtract { left, right } => {
                let (l, r) = (self.eval(*left, raw), self.eval(*right, raw));
                l.iter().zip(&r).map(|(a, b)| b - a).collect()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn props(list: &[(&str, Value)]) -> Vec<(String, Value)> {
        list.iter().map(|(n, v)| (n.to_string(), v.clone())).collect()
    }

    #[test]
    fn daqmx_scaler_then_linear_then_polynomial() {
        let p = props(&[
            ("NI_Number_Of_Scales", Value::UInt(3)),
            ("NI_Scale[1]_Scale_Type", Value::String("Linear".into())),
            ("NI_Scale[1]_Linear_Slope", Value::Float(2.0)),
            ("NI_Scale[1]_Linear_Y_Intercept", Value::Float(1.0)),
            ("NI_Scale[1]_Linear_Input_Source", Value::UInt(0)),
            ("NI_Scale[2]_Scale_Type", Value::String("Polynomial".into())),
            ("NI_Scale[2]_Polynomial_Coefficients_Size", Value::UInt(3)),
            ("NI_Scale[2]_Polynomial_Coefficients[0]", Value::Float(0.5)),
            ("NI_Scale[2]_Polynomial_Coefficients[1]", Value::Float(0.0)),
            ("NI_Scale[2]_Polynomial_Coefficients[2]", Value::Float(1.0)),
            ("NI_Scale[2]_Polynomial_Input_Source", Value::UInt(1)),
        ]);
        let Found::Some(s) = find(&[&p]) else { panic!("no scaling") };
        assert_eq!(s.sources(), vec![0]);
        // raw 3 → 7 → 0.5 + 49
        assert_eq!(s.apply(&|id| if id == 0 { vec![3.0] } else { vec![] }), vec![49.5]);
    }

    #[test]
    fn cycles_and_unknown_types_read_unscaled() {
        let cyc = props(&[
            ("NI_Number_Of_Scales", Value::UInt(1)),
            ("NI_Scale[0]_Scale_Type", Value::String("Linear".into())),
            ("NI_Scale[0]_Linear_Slope", Value::Float(2.0)),
            ("NI_Scale[0]_Linear_Y_Intercept", Value::Float(1.0)),
            ("NI_Scale[0]_Linear_Input_Source", Value::UInt(0)),
        ]);
        assert!(matches!(find(&[&cyc]), Found::Unsupported(_)));
        let rtd = props(&[("NI_Scale[0]_Scale_Type", Value::String("RTD".into()))]);
        assert!(matches!(find(&[&rtd]), Found::Unsupported(_)));
        let scaled = props(&[
            ("NI_Scale[0]_Scale_Type", Value::String("RTD".into())),
            ("NI_Scaling_Status", Value::String("scaled".into())),
        ]);
        assert_eq!(find(&[&scaled]), Found::None);
    }
}
