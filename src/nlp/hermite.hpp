// Cubic Hermite segments: evaluation with derivatives with respect to the node values and the
// segment's duration, and the closed-form integrals of squared values and derivatives (the Gram
// matrices) used by the integral costs. Internal to the nlp module.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace stride::nlp::hermite {

// A segment p(tau) on [0, h] from nodes (x0, v0) to (x1, v1). For derivative order o of p at tau,
// basis() gives d p^(o) / d (x0, v0, x1, v1) and dh() the 4 coefficients of
// d p^(o) / d h = dh . (x0, v0, x1, v1). d p^(o) / d tau is p^(o+1).
struct Basis {
  Eigen::Vector4d value;  // d p^(o) / d n
  Eigen::Vector4d dtau;   // d p^(o+1) / d n (so that d p^(o)/d tau = dtau . n)
  Eigen::Vector4d dh;     // d/dh of value (as a row acting on n)
};

// m(o)_j = d^o/dtau^o tau^j.
inline Eigen::Vector4d monomials(double tau, int o) {
  const double t2 = tau * tau;
  switch (o) {
    case 0:
      return {1, tau, t2, t2 * tau};
    case 1:
      return {0, 1, 2 * tau, 3 * t2};
    case 2:
      return {0, 0, 2, 6 * tau};
    case 3:
      return {0, 0, 0, 6};
    default:
      return {0, 0, 0, 0};
  }
}

// p = a0 + a1 tau + a2 tau^2 + a3 tau^3 with a = C(h) n: C and its first two derivatives in h
// (rows a0..a3, columns x0, v0, x1, v1; ddc may be null).
inline void coefficients(double h, Eigen::Matrix4d& c, Eigen::Matrix4d& dc, Eigen::Matrix4d* ddc = nullptr) {
  const double ih = 1.0 / h, ih2 = ih * ih, ih3 = ih2 * ih, ih4 = ih3 * ih;
  c << 1, 0, 0, 0,  //
      0, 1, 0, 0,   //
      -3 * ih2, -2 * ih, 3 * ih2, -ih,  //
      2 * ih3, ih2, -2 * ih3, ih2;
  dc << 0, 0, 0, 0,  //
      0, 0, 0, 0,    //
      6 * ih3, 2 * ih2, -6 * ih3, ih2,  //
      -6 * ih4, -2 * ih3, 6 * ih4, -2 * ih3;
  if (ddc == nullptr) return;
  const double ih5 = ih4 * ih;
  *ddc << 0, 0, 0, 0,  //
      0, 0, 0, 0,      //
      -18 * ih4, -4 * ih3, 18 * ih4, -2 * ih3,  //
      24 * ih5, 6 * ih4, -24 * ih5, 6 * ih4;
}

inline Basis basis(double tau, double h, int order) {
  Eigen::Matrix4d c, dc;
  coefficients(h, c, dc);
  Basis b;
  const Eigen::Vector4d m = monomials(tau, order);
  b.value = c.transpose() * m;
  b.dtau = c.transpose() * monomials(tau, order + 1);
  b.dh = dc.transpose() * m;
  return b;
}

// The second derivatives of the segment of order o in (tau, h), as rows acting on the nodes
// n = (x0, v0, x1, v1): tt = d^2 p^(o) / d tau^2 (= the basis of order o + 2), th = d^2 p^(o) /
// d tau d h, hh = d^2 p^(o) / d h^2. For the switch times' rows of the exact Hessian (a switch
// time moves tau and h of every segment of its phase linearly).
struct Basis2 {
  Eigen::Vector4d tt, th, hh;
};

inline Basis2 basis_second(double tau, double h, int order) {
  Eigen::Matrix4d c, dc, ddc;
  coefficients(h, c, dc, &ddc);
  Basis2 b;
  b.tt = c.transpose() * monomials(tau, order + 2);
  b.th = dc.transpose() * monomials(tau, order + 1);
  b.hh = ddc.transpose() * monomials(tau, order);
  return b;
}

// Gram matrices G_k(h) with integral_0^h (p^(k))^2 dtau = n^T G_k n, k = 0, 1, 2, and dG/dh.
// Each entry is a constant times h^(b_k + e_i + e_j), e = 1 for the two rate entries.
inline void gram(int k, double h, Eigen::Matrix4d& g, Eigen::Matrix4d& dg, Eigen::Matrix4d* ddg = nullptr) {
  static const double k0[4][4] = {{156, 22, 54, -13}, {22, 4, 13, -3}, {54, 13, 156, -22},
                                  {-13, -3, -22, 4}};
  static const double k1[4][4] = {{36, 3, -36, 3}, {3, 4, -3, -1}, {-36, -3, 36, -3},
                                  {3, -1, -3, 4}};
  static const double k2[4][4] = {{12, 6, -12, 6}, {6, 4, -6, 2}, {-12, -6, 12, -6},
                                  {6, 2, -6, 4}};
  const double(*kk)[4] = k == 0 ? k0 : (k == 1 ? k1 : k2);
  const double scale = k == 0 ? 1.0 / 420 : (k == 1 ? 1.0 / 30 : 1.0);
  const int base = k == 0 ? 1 : (k == 1 ? -1 : -3);
  static const int e[4] = {0, 1, 0, 1};
  // h^base, h^(base+1), h^(base+2) by products (this runs per segment and cost term in every
  // evaluation; std::pow was 6 % of a costed solve).
  const double ih = 1.0 / h;
  double hb = 1.0;
  for (int q = 0; q < (base < 0 ? -base : base); ++q) hb *= base < 0 ? ih : h;
  const double powers[3] = {hb, hb * h, hb * h * h};
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      const int p = base + e[i] + e[j];
      const double hp = powers[e[i] + e[j]];
      g(i, j) = scale * kk[i][j] * hp;
      dg(i, j) = scale * kk[i][j] * p * hp * ih;
      if (ddg) (*ddg)(i, j) = scale * kk[i][j] * p * (p - 1) * hp * ih * ih;
    }
  }
}

// integral_0^h p dtau = c . n, and dc/dh.
inline Eigen::Vector4d integral(double h) { return {h / 2, h * h / 12, h / 2, -h * h / 12}; }
inline Eigen::Vector4d integral_dh(double h) { return {0.5, h / 6, 0.5, -h / 6}; }
inline Eigen::Vector4d integral_ddh() { return {0.0, 1.0 / 6, 0.0, -1.0 / 6}; }

}  // namespace stride::nlp::hermite
