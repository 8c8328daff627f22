//! A linear state-space model x' = A x + B u, y = C x + D u, in continuous time (x' = ẋ) or
//! sampled at a period T (x' = x_{k+1}): its frequency response, poles and (single-input,
//! single-output) zeros, and the zero-order-hold discretisation of a continuous model.
//!
//! - Frequency response: H(f) = C (λI − A)⁻¹ B + D with λ = j2πf (continuous) or
//!   λ = e^{j2πfT} (sampled).
//! - Poles: the eigenvalues of A (nalgebra's Schur decomposition); a sampled pole z is also
//!   given as its continuous equivalent s = ln(z)/T.
//! - Zeros (SISO): the eigenvalues of the zero dynamics. With relative degree r (the first k
//!   with C A^{k−1} B ≠ 0), u = −(C A^{r−1} B)⁻¹ C A^r x keeps y ≡ 0 on the subspace
//!   ker[C; CA; …; CA^{r−1}], where x' = (I − B (C A^{r−1} B)⁻¹ C A^{r−1}) A x; with D ≠ 0
//!   the zeros are the eigenvalues of A − B D⁻¹ C. Modes that one input or output does not
//!   reach appear as both a pole and a zero; [`cancel`] removes such pairs.
//!
//! Must not: accept non-finite matrices (the eigenvalue iteration would not end), or panic on
//! a singular (λI − A): that frequency is skipped with an error.

use super::LinearError;
use nalgebra::{Complex, DMatrix, DVector, SymmetricEigen};

/// Whether a model is continuous or sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Domain {
    /// x' = ẋ.
    Continuous,
    /// x' = x_{k+1}, sampled every `dt_s` seconds.
    Sampled {
        /// Sample period T [s].
        dt_s: f64,
    },
}

/// A linear state-space model (see the module doc). Literature names A, B, C, D.
#[derive(Debug, Clone, PartialEq)]
#[allow(non_snake_case)]
pub struct StateSpace {
    /// State matrix A (n × n).
    pub A: DMatrix<f64>,
    /// Input matrix B (n × m).
    pub B: DMatrix<f64>,
    /// Output matrix C (p × n).
    pub C: DMatrix<f64>,
    /// Feed-through D (p × m).
    pub D: DMatrix<f64>,
    /// Continuous or sampled.
    pub domain: Domain,
}

/// Relative tolerance below which C A^k B counts as zero when finding the relative degree.
const DEGREE_TOL: f64 = 1e-10;

#[allow(non_snake_case)]
impl StateSpace {
    /// A model from its matrices; refuses inconsistent shapes and non-finite entries.
    pub fn new(
        A: DMatrix<f64>,
        B: DMatrix<f64>,
        C: DMatrix<f64>,
        D: DMatrix<f64>,
        domain: Domain,
    ) -> Result<Self, LinearError> {
        let n = A.nrows();
        let shapes_ok = A.ncols() == n
            && B.nrows() == n
            && C.ncols() == n
            && D.nrows() == C.nrows()
            && D.ncols() == B.ncols();
        if !shapes_ok {
            return Err(LinearError::Shape {
                a: (A.nrows(), A.ncols()),
                b: (B.nrows(), B.ncols()),
                c: (C.nrows(), C.ncols()),
                d: (D.nrows(), D.ncols()),
            });
        }
        for (name, m) in [("A", &A), ("B", &B), ("C", &C), ("D", &D)] {
            if let Some(i) = m.iter().position(|v| !v.is_finite()) {
                return Err(LinearError::NonFinite {
                    what: name,
                    index: i,
                });
            }
        }
        if let Domain::Sampled { dt_s } = domain {
            if !(dt_s.is_finite() && dt_s > 0.0) {
                return Err(LinearError::BadPeriod { dt_s });
            }
        }
        Ok(Self { A, B, C, D, domain })
    }

    /// Number of states n.
    pub fn states(&self) -> usize {
        self.A.nrows()
    }
    /// Number of inputs m.
    pub fn inputs(&self) -> usize {
        self.B.ncols()
    }
    /// Number of outputs p.
    pub fn outputs(&self) -> usize {
        self.C.nrows()
    }

    /// The single-input, single-output model from `input` to `output`.
    pub fn siso(&self, input: usize, output: usize) -> Result<Self, LinearError> {
        if input >= self.inputs() || output >= self.outputs() {
            return Err(LinearError::NoSuchChannel {
                input,
                output,
                inputs: self.inputs(),
                outputs: self.outputs(),
            });
        }
        Ok(Self {
            A: self.A.clone(),
            B: self.B.columns(input, 1).into_owned(),
            C: self.C.rows(output, 1).into_owned(),
            D: DMatrix::from_element(1, 1, self.D[(output, input)]),
            domain: self.domain,
        })
    }

    /// The point λ of the transfer function at frequency `f_hz`: j2πf or e^{j2πfT}.
    pub fn lambda(&self, f_hz: f64) -> Complex<f64> {
        let w = std::f64::consts::TAU * f_hz;
        match self.domain {
            Domain::Continuous => Complex::new(0.0, w),
            Domain::Sampled { dt_s } => Complex::from_polar(1.0, w * dt_s),
        }
    }

    /// H(f) = C (λI − A)⁻¹ B + D (p × m) at `f_hz`; an error where λI − A is singular (a pole
    /// on the unit circle / imaginary axis at that frequency).
    pub fn response(&self, f_hz: f64) -> Result<DMatrix<Complex<f64>>, LinearError> {
        let n = self.states();
        let lam = self.lambda(f_hz);
        let mut m: DMatrix<Complex<f64>> = self.A.map(|a| Complex::new(-a, 0.0));
        for i in 0..n {
            m[(i, i)] += lam;
        }
        let b = self.B.map(|v| Complex::new(v, 0.0));
        let x = m.lu().solve(&b).ok_or(LinearError::SingularAt { f_hz })?;
        let c = self.C.map(|v| Complex::new(v, 0.0));
        Ok(c * x + self.D.map(|v| Complex::new(v, 0.0)))
    }

    /// H(f) of input 0 to output 0.
    pub fn siso_response(&self, f_hz: f64) -> Result<Complex<f64>, LinearError> {
        if self.inputs() == 0 || self.outputs() == 0 {
            return Err(LinearError::NoSuchChannel {
                input: 0,
                output: 0,
                inputs: self.inputs(),
                outputs: self.outputs(),
            });
        }
        Ok(self.response(f_hz)?[(0, 0)])
    }

    /// Eigenvalues of A (z-plane for a sampled model, s-plane for a continuous one).
    pub fn poles(&self) -> Vec<Complex<f64>> {
        if self.states() == 0 {
            return Vec::new();
        }
        self.A.complex_eigenvalues().iter().copied().collect()
    }

    /// Zeros of the SISO model from input 0 to output 0 (module doc); empty when the
    /// response is identically zero.
    pub fn zeros(&self) -> Vec<Complex<f64>> {
        let n = self.states();
        if n == 0 || self.inputs() == 0 || self.outputs() == 0 {
            return Vec::new();
        }
        let b = self.B.column(0).into_owned();
        let c = self.C.row(0).into_owned();
        let d = self.D[(0, 0)];
        let scale = self.A.amax().max(1e-300);
        if d.abs() > DEGREE_TOL * (c.amax() * b.amax()).max(1e-300) {
            let m = &self.A - (&b * &c) / d;
            return m.complex_eigenvalues().iter().copied().collect();
        }
        // Relative degree r: the first k with C A^{k−1} B ≠ 0.
        let mut rows: Vec<nalgebra::RowDVector<f64>> = Vec::with_capacity(n);
        let mut cak = c.clone();
        let mut r = 0;
        let mut markov = 0.0;
        for k in 1..=n {
            let v = (&cak * &b)[(0, 0)];
            let size = cak.amax() * b.amax();
            rows.push(cak.clone());
            if v.abs() > DEGREE_TOL * size.max(1e-300) && size > 0.0 {
                r = k;
                markov = v;
                break;
            }
            cak = &cak * &self.A;
            if cak.amax() <= 1e-300 * scale {
                break;
            }
        }
        if r == 0 {
            return Vec::new();
        }
        if r == n {
            return Vec::new();
        }
        let obs = DMatrix::from_rows(&rows);
        // Orthonormal basis of ker(obs): eigenvectors of the projector I − Oᵀ(OOᵀ)⁻¹O with
        // eigenvalue 1.
        let gram = &obs * obs.transpose();
        let Some(inv) = gram.try_inverse() else {
            return Vec::new();
        };
        let proj = DMatrix::identity(n, n) - obs.transpose() * inv * &obs;
        let eig = SymmetricEigen::new((&proj + proj.transpose()) * 0.5);
        let mut basis = Vec::with_capacity(n - r);
        for (i, val) in eig.eigenvalues.iter().enumerate() {
            if *val > 0.5 {
                basis.push(eig.eigenvectors.column(i).into_owned());
            }
        }
        if basis.len() != n - r {
            return Vec::new();
        }
        let nb = DMatrix::from_columns(&basis);
        // The last row pushed is C A^{r−1}.
        let car1 = rows[r - 1].clone();
        let m = (DMatrix::identity(n, n) - (&b * &car1) / markov) * &self.A;
        let z = nb.transpose() * m * &nb;
        z.complex_eigenvalues().iter().copied().collect()
    }

    /// The zero-order-hold discretisation of a continuous model over `dt_s`: A_d = e^{A T},
    /// B_d = ∫₀ᵀ e^{Aσ} dσ B (one exponential of the augmented matrix [[A, B], [0, 0]] T);
    /// C and D unchanged. A sampled model is returned as it is.
    pub fn zoh(&self, dt_s: f64) -> Result<Self, LinearError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(LinearError::BadPeriod { dt_s });
        }
        if let Domain::Sampled { .. } = self.domain {
            return Ok(self.clone());
        }
        let (n, m) = (self.states(), self.inputs());
        let mut aug = DMatrix::zeros(n + m, n + m);
        aug.view_mut((0, 0), (n, n)).copy_from(&(&self.A * dt_s));
        aug.view_mut((0, n), (n, m)).copy_from(&(&self.B * dt_s));
        let e = aug.exp();
        Self::new(
            e.view((0, 0), (n, n)).into_owned(),
            e.view((0, n), (n, m)).into_owned(),
            self.C.clone(),
            self.D.clone(),
            Domain::Sampled { dt_s },
        )
    }
}

/// A sampled pole or zero z as its continuous equivalent s = ln(z)/T; a continuous one as is.
pub fn s_plane(p: Complex<f64>, domain: Domain) -> Complex<f64> {
    match domain {
        Domain::Continuous => p,
        Domain::Sampled { dt_s } => p.ln() / dt_s,
    }
}

/// Natural frequency [Hz] and damping ratio of an s-plane root (damping 1 for a real root
/// at the origin).
pub fn natural_frequency_and_damping(s: Complex<f64>) -> (f64, f64) {
    let wn = s.norm();
    let zeta = if wn > 0.0 { -s.re / wn } else { 1.0 };
    (wn / std::f64::consts::TAU, zeta)
}

/// Poles and zeros with every pair closer than `tol` (relative to max(1, |p|)) removed: the
/// modes an input or output does not reach.
pub fn cancel(
    poles: &[Complex<f64>],
    zeros: &[Complex<f64>],
    tol: f64,
) -> (Vec<Complex<f64>>, Vec<Complex<f64>>) {
    let mut p: Vec<Complex<f64>> = poles.to_vec();
    let mut z: Vec<Complex<f64>> = Vec::with_capacity(zeros.len());
    for zero in zeros {
        let hit = p
            .iter()
            .enumerate()
            .filter(|(_, pole)| (*pole - zero).norm() <= tol * pole.norm().max(1.0))
            .min_by(|a, b| (a.1 - zero).norm().total_cmp(&(b.1 - zero).norm()))
            .map(|(i, _)| i);
        match hit {
            Some(i) => {
                p.remove(i);
            }
            None => z.push(*zero),
        }
    }
    (p, z)
}

/// The column vector of a slice (for building inputs and outputs).
pub fn column(v: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(v)
}

#[cfg(test)]
#[allow(non_snake_case)]
mod tests {
    use super::*;

    fn second_order(wn: f64, zeta: f64) -> StateSpace {
        // ẍ = −wn² x − 2ζwn ẋ + wn² u, y = x: H(s) = wn² / (s² + 2ζwn s + wn²).
        StateSpace::new(
            DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -wn * wn, -2.0 * zeta * wn]),
            DMatrix::from_row_slice(2, 1, &[0.0, wn * wn]),
            DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
            DMatrix::zeros(1, 1),
            Domain::Continuous,
        )
        .expect("model")
    }

    #[test]
    fn continuous_response_poles_and_zoh_match_the_transfer_function() {
        let (wn, zeta) = (10.0, 0.3);
        let g = second_order(wn, zeta);
        for f in [0.1, 1.0, 1.6, 5.0] {
            let s = Complex::new(0.0, std::f64::consts::TAU * f);
            let exact = wn * wn / (s * s + s * 2.0 * zeta * wn + wn * wn);
            let h = g.siso_response(f).expect("response");
            assert!((h - exact).norm() < 1e-12 * exact.norm());
        }
        let mut p = g.poles();
        p.sort_by(|a, b| a.im.total_cmp(&b.im));
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        assert!((p[1] - Complex::new(-zeta * wn, wd)).norm() < 1e-10);
        // ZOH: the sampled poles are e^{sT}, and at DC the gain is unchanged.
        let dt = 0.01;
        let d = g.zoh(dt).expect("zoh");
        for pole in d.poles() {
            let s = s_plane(pole, d.domain);
            assert!(p.iter().any(|q| (q - s).norm() < 1e-9), "{s}");
        }
        let dc = d.siso_response(0.0).expect("dc");
        assert!((dc - Complex::new(1.0, 0.0)).norm() < 1e-12);
        let (f, z) = natural_frequency_and_damping(p[1]);
        assert!((f - wn / std::f64::consts::TAU).abs() < 1e-12 && (z - zeta).abs() < 1e-12);
    }

    #[test]
    fn zeros_of_a_known_transfer_function_are_found_at_every_relative_degree() {
        // H(s) = (s + 2)(s + 5) / ((s + 1)(s + 3)(s + 4)(s + 6)) in controllable form.
        let den = [1.0, 14.0, 67.0, 126.0, 72.0]; // (s+1)(s+3)(s+4)(s+6)
        let num = [1.0, 7.0, 10.0]; // (s+2)(s+5)
        let n = 4;
        let mut a = DMatrix::zeros(n, n);
        for i in 0..n - 1 {
            a[(i, i + 1)] = 1.0;
        }
        for j in 0..n {
            a[(n - 1, j)] = -den[n - j];
        }
        let mut b = DMatrix::zeros(n, 1);
        b[(n - 1, 0)] = 1.0;
        let mut c = DMatrix::zeros(1, n);
        c[(0, 0)] = num[2];
        c[(0, 1)] = num[1];
        c[(0, 2)] = num[0];
        let g = StateSpace::new(a, b, c, DMatrix::zeros(1, 1), Domain::Continuous).expect("g");
        let mut z: Vec<f64> = g.zeros().iter().map(|z| z.re).collect();
        z.sort_by(f64::total_cmp);
        assert_eq!(z.len(), 2);
        assert!(
            (z[0] + 5.0).abs() < 1e-8 && (z[1] + 2.0).abs() < 1e-8,
            "{z:?}"
        );
        // With a feed-through the zeros are those of num + D den.
        let mut g2 = g.clone();
        g2.D[(0, 0)] = 1.0;
        assert_eq!(g2.zeros().len(), 4);
        // Cancellation keeps the poles no zero sits on.
        let (p, z) = cancel(&g.poles(), &[Complex::new(-3.0, 0.0)], 1e-6);
        assert_eq!((p.len(), z.len()), (3, 0));
    }

    #[test]
    fn bad_models_are_refused() {
        let e = StateSpace::new(
            DMatrix::zeros(2, 2),
            DMatrix::zeros(3, 1),
            DMatrix::zeros(1, 2),
            DMatrix::zeros(1, 1),
            Domain::Continuous,
        );
        assert!(matches!(e, Err(LinearError::Shape { .. })));
        let mut a = DMatrix::zeros(2, 2);
        a[(1, 0)] = f64::NAN;
        let e = StateSpace::new(
            a,
            DMatrix::zeros(2, 1),
            DMatrix::zeros(1, 2),
            DMatrix::zeros(1, 1),
            Domain::Continuous,
        );
        assert!(matches!(e, Err(LinearError::NonFinite { what: "A", .. })));
        // A pure integrator at DC is singular.
        let i = StateSpace::new(
            DMatrix::zeros(1, 1),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::zeros(1, 1),
            Domain::Continuous,
        )
        .expect("integrator");
        assert!(matches!(
            i.siso_response(0.0),
            Err(LinearError::SingularAt { .. })
        ));
    }
}
