//! Jets: a value with its first three derivatives along a parameter, the form in which paths
//! hand poses to the reference, the controllers and the charts (eq. (27)–(30) need the path's
//! pose and its first three derivatives at τ*).

/// A value and its first three derivatives with respect to the path parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet<V> {
    /// f(s).
    pub value: V,
    /// f'(s).
    pub d1: V,
    /// f''(s).
    pub d2: V,
    /// f'''(s).
    pub d3: V,
}

impl<V: Copy + std::ops::Add<Output = V> + std::ops::Mul<f64, Output = V>> Jet<V> {
    /// The jet at `s + h` from its own third-order Taylor series: the value to O(h⁴), the
    /// derivatives to O(h³), O(h²) and O(h).
    ///
    /// ```
    /// use dqmr::jet::Jet;
    /// // A cubic is its own Taylor series: x³ at 1 carried to 1.5.
    /// let cube = Jet { value: 1.0, d1: 3.0, d2: 6.0, d3: 6.0 }.shifted(0.5);
    /// assert_eq!([cube.value, cube.d1, cube.d2, cube.d3], [3.375, 6.75, 9.0, 6.0]);
    /// ```
    #[inline]
    pub fn shifted(&self, h: f64) -> Self {
        Jet {
            value: self.value + (self.d1 + (self.d2 + self.d3 * (h / 3.0)) * (h / 2.0)) * h,
            d1: self.d1 + (self.d2 + self.d3 * (h / 2.0)) * h,
            d2: self.d2 + self.d3 * h,
            d3: self.d3,
        }
    }
}
