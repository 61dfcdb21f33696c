// Explicit Runge-Kutta steps over any system with
//   void Derivative(double t, double t_select, const State& x, State* xdot, Workspace* ws) const
// and int MovingStates() const: the leading states that move. The trailing ones have a zero
// derivative (an ideal plant's servo angles and saturation time): they stay out of the
// embedded error estimate, and a Jet state's Dormand-Prince steps copy them (Advance).
// `t_select` is the step's midpoint: piecewise-smooth right-hand sides (the instant-switch
// gait) use it to evaluate every stage of a step on the same piece. Callers end steps at the
// system's breakpoints, so each step integrates a smooth function and keeps full order.
// t and h are doubles, or the state's scalar where the breakpoints move with a parameter
// (the gait period): then the derivative of the step with respect to it flows through h.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "tiltopt/core/types.h"

namespace tiltopt {

// What Rk4Step calls after its first stage when given nothing.
struct NoStageHook {
  template <class Workspace>
  void operator()(const Workspace&) const {}
};

// *out = x + h * increment. A Jet state sums only the first `moving` states; the rest, whose
// derivatives are zero, keep x's values (x + h 0): in the Dormand-Prince stages, which sum up
// to twelve terms, five constant states of 25 were 4 % of a dop853 Jet run's instructions.
// Doubles (and a batch's Lanes) take the whole fixed-size sum, unrolled in Eigen's packets,
// which a run-time head is not. Rk4 sums its one or four terms over the whole state, where
// the run-time head cost more than it saved (a Jet<8> run +14 % instructions).
template <class State, class Factor, class Increment>
void Advance(const State& x, const Factor& h, const Increment& increment, int moving, State* out) {
  if constexpr (kTakesDoubleFactors<typename State::Scalar>) {
    out->head(moving).noalias() = x.head(moving) + h * increment.head(moving);
    for (int i = moving; i < x.size(); ++i) (*out)[i] = x[i];
  } else {
    out->noalias() = x + h * increment;
  }
}

// The stages of one rk4 step and the state each is evaluated at, kept by the caller from
// step to step: a ceres::Jet state constructed afresh is zeroed first, each of them every step.
template <class State>
struct Rk4Stages {
  State k1, k2, k3, k4, x_stage;
};

// Classical fourth-order Runge-Kutta, one step of size h from (t, x). after_first_stage(*ws)
// sees the workspace of f(t, x), the system at the step's start, with no evaluation of its
// own (the run-health rows read the decoupling margin there). A double h multiplies a Jet
// state's stages as a double (kTakesDoubleFactors): the same values as a Jet h without
// derivative, at one multiplication per direction instead of two and an addition.
template <class System, class State, class Workspace, class Time, class Hook = NoStageHook>
void Rk4Step(const System& sys, const Time& t, const Time& h, const State& x, State* x_next,
             Workspace* ws, Rk4Stages<State>* stages, Hook&& after_first_stage = {}) {
  using Scalar = typename State::Scalar;
  using Factor = TimeFactor<Time, Scalar>;
  const double t_select = Value(t) + 0.5 * Value(h);
  const Factor half_h(0.5 * h), full_h(h), sixth_h(WithValue(Factor(h / 6.0), Value(h) / 6.0));
  State &k1 = stages->k1, &k2 = stages->k2, &k3 = stages->k3, &k4 = stages->k4,
        &x_stage = stages->x_stage;
  sys.Derivative(t, t_select, x, &k1, ws);
  after_first_stage(*ws);
  x_stage.noalias() = x + half_h * k1;
  sys.Derivative(t + 0.5 * h, t_select, x_stage, &k2, ws);
  x_stage.noalias() = x + half_h * k2;
  sys.Derivative(t + 0.5 * h, t_select, x_stage, &k3, ws);
  x_stage.noalias() = x + full_h * k3;
  sys.Derivative(t + h, t_select, x_stage, &k4, ws);
  x_next->noalias() = x + sixth_h * (k1 + Factor(2) * (k2 + k3) + k4);
}

// The seven stages of one Dormand-Prince step. k1 = f(t, x) is an input (first same as
// last: the previous accepted step's k7 when it ends on the same smooth piece), k7 =
// f(t + h, x_next) an output; all seven give the step's dense output.
template <class State>
struct Dopri5Stages {
  State k1, k2, k3, k4, k5, k6, k7;
  State x_stage;  // where a stage is evaluated (kept: see Rk4Stages)
};

// Dormand-Prince 5(4): one trial step of size h from (t, x), with stages->k1 = f(t, x) given
// (evaluated with this step's t_select). Writes the fifth-order solution to *x_next, fills
// stages k2..k7, and returns the scaled RMS norm of the embedded error estimate (accept when
// <= 1), computed on the double values of the state. Six evaluations per step.
template <class System, class State, class Workspace, class Time>
double Dopri5Step(const System& sys, const Time& t, const Time& h, const State& x,
                  Dopri5Stages<State>* stages, State* x_next, Workspace* ws, double rtol,
                  double atol) {
  const double ts = Value(t) + 0.5 * Value(h);
  // Butcher tableau of Dormand & Prince (1980).
  constexpr double a21 = 1.0 / 5.0;
  constexpr double a31 = 3.0 / 40.0, a32 = 9.0 / 40.0;
  constexpr double a41 = 44.0 / 45.0, a42 = -56.0 / 15.0, a43 = 32.0 / 9.0;
  constexpr double a51 = 19372.0 / 6561.0, a52 = -25360.0 / 2187.0, a53 = 64448.0 / 6561.0,
                   a54 = -212.0 / 729.0;
  constexpr double a61 = 9017.0 / 3168.0, a62 = -355.0 / 33.0, a63 = 46732.0 / 5247.0,
                   a64 = 49.0 / 176.0, a65 = -5103.0 / 18656.0;
  constexpr double b1 = 35.0 / 384.0, b3 = 500.0 / 1113.0, b4 = 125.0 / 192.0,
                   b5 = -2187.0 / 6784.0, b6 = 11.0 / 84.0;
  // b - b*, the difference of the fifth- and fourth-order weights.
  constexpr double e1 = 71.0 / 57600.0, e3 = -71.0 / 16695.0, e4 = 71.0 / 1920.0,
                   e5 = -17253.0 / 339200.0, e6 = 22.0 / 525.0, e7 = -1.0 / 40.0;
  const State& k1 = stages->k1;
  State &k2 = stages->k2, &k3 = stages->k3, &k4 = stages->k4, &k5 = stages->k5, &k6 = stages->k6,
        &k7 = stages->k7;
  // The tableau's coefficients stay doubles: a ceres::Jet times a double costs one
  // multiplication per direction, a Jet times a Jet(double) three, for the same values.
  State& x_stage = stages->x_stage;
  const int n = sys.MovingStates();
  Advance(x, h, a21 * k1, n, &x_stage);
  sys.Derivative(WithValue(t + h / 5.0, Value(t) + Value(h) / 5.0), ts, x_stage, &k2, ws);
  Advance(x, h, a31 * k1 + a32 * k2, n, &x_stage);
  sys.Derivative(t + 0.3 * h, ts, x_stage, &k3, ws);
  Advance(x, h, a41 * k1 + a42 * k2 + a43 * k3, n, &x_stage);
  sys.Derivative(t + 0.8 * h, ts, x_stage, &k4, ws);
  Advance(x, h, a51 * k1 + a52 * k2 + a53 * k3 + a54 * k4, n, &x_stage);
  sys.Derivative(t + 8.0 / 9.0 * h, ts, x_stage, &k5, ws);
  Advance(x, h, a61 * k1 + a62 * k2 + a63 * k3 + a64 * k4 + a65 * k5, n, &x_stage);
  sys.Derivative(t + h, ts, x_stage, &k6, ws);
  Advance(x, h, b1 * k1 + b3 * k3 + b4 * k4 + b5 * k5 + b6 * k6, n, x_next);
  sys.Derivative(t + h, ts, *x_next, &k7, ws);
  // The error estimate only decides acceptance and the next step: on the double values (the
  // same arithmetic as a Jet's value part, so the same bits), no derivative work.
  const double hv = Value(h);
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const double err = hv * (e1 * Value(k1[i]) + e3 * Value(k3[i]) + e4 * Value(k4[i]) +
                             e5 * Value(k5[i]) + e6 * Value(k6[i]) + e7 * Value(k7[i]));
    const double scale =
        atol + rtol * std::max(std::abs(Value(x[i])), std::abs(Value((*x_next)[i])));
    const double r = err / scale;
    sum += r * r;
  }
  const double norm = std::sqrt(sum / static_cast<double>(n));
  return std::isfinite(norm) ? norm : std::numeric_limits<double>::infinity();
}

// Dense output of an accepted Dormand-Prince step from (t, x) to (t + h, x_next): the
// continuous extension of order 4 of Hairer, Norsett & Wanner, Solving Ordinary Differential
// Equations I, sec. II.6 (as in their DOPRI5 code), for the N components starting at `first`
// (N = 3 at kPosition: the position only). It matches x and x_next, and f at both ends. h is
// a double, or a T where the step's length moves with a parameter (as in Dopri5Step). Its
// coefficients are computed once, so that each instant costs a few flops per component.
template <class S, int N>
class Dopri5Interpolant {
 public:
  using Vector = Eigen::Matrix<S, N, 1>;

  // The continuous extension of the step from x to x_next of size h with stages k, on the N
  // components from `first`.
  template <class State, class Time>
  Dopri5Interpolant(const State& x, const State& x_next, const Dopri5Stages<State>& k,
                    const Time& h, int first = 0) {
    constexpr double d1 = -12715105075.0 / 11282082432.0, d3 = 87487479700.0 / 32700410799.0,
                     d4 = -10690763975.0 / 1880347072.0, d5 = 701980252875.0 / 199316789632.0,
                     d6 = -1453857185.0 / 822651844.0, d7 = 69997945.0 / 29380423.0;
    const auto seg = [first](const State& v) { return v.template segment<N>(first); };
    const S hh(h);
    x_ = seg(x);
    diff_ = seg(x_next) - x_;
    bspl_ = hh * seg(k.k1) - diff_;
    r4_ = diff_ - hh * seg(k.k7) - bspl_;
    r5_ = hh * (S(d1) * seg(k.k1) + S(d3) * seg(k.k3) + S(d4) * seg(k.k4) + S(d5) * seg(k.k5) +
                S(d6) * seg(k.k6) + S(d7) * seg(k.k7));
  }

  // The state at t + theta h, theta in [0, 1].
  Vector At(double theta) const {
    const S th(theta), th1(1.0 - theta);
    return x_ + th * (diff_ + th1 * (bspl_ + th * (r4_ + th1 * r5_)));
  }

 private:
  Vector x_, diff_, bspl_, r4_, r5_;
};

// One instant of the continuous extension (see Dopri5Interpolant).
template <int N, class State, class Time>
Eigen::Matrix<typename State::Scalar, N, 1> Dopri5DenseOutput(const State& x, const State& x_next,
                                                              const Dopri5Stages<State>& k,
                                                              const Time& h, double theta,
                                                              int first = 0) {
  return Dopri5Interpolant<typename State::Scalar, N>(x, x_next, k, h, first).At(theta);
}

// Dormand & Prince's 8(5,3) pair (DOP853: Hairer, Norsett & Wanner, Solving ODEs I, sec.
// II.10, with the coefficients of their dop853 code): nodes c, stages a (zeros left out),
// weights b, and the two embedded estimates (5th order from er, 3rd order from b - bhh).
struct Dop853Tableau {
  static constexpr double c2 = 0.526001519587677318785587544488e-01,
                          c3 = 0.789002279381515978178381316732e-01,
                          c4 = 0.118350341907227396726757197510e+00,
                          c5 = 0.281649658092772603273242802490e+00,
                          c6 = 0.333333333333333333333333333333e+00, c7 = 0.25e+00,
                          c8 = 0.307692307692307692307692307692e+00,
                          c9 = 0.651282051282051282051282051282e+00, c10 = 0.6e+00,
                          c11 = 0.857142857142857142857142857142e+00;
  static constexpr double b1 = 5.42937341165687622380535766363e-2,
                          b6 = 4.45031289275240888144113950566e0,
                          b7 = 1.89151789931450038304281599044e0,
                          b8 = -5.8012039600105847814672114227e0,
                          b9 = 3.1116436695781989440891606237e-1,
                          b10 = -1.52160949662516078556178806805e-1,
                          b11 = 2.01365400804030348374776537501e-1,
                          b12 = 4.47106157277725905176885569043e-2;
  static constexpr double bhh1 = 0.244094488188976377952755905512e+00,
                          bhh2 = 0.733846688281611857341361741547e+00,
                          bhh3 = 0.220588235294117647058823529412e-01;
  static constexpr double er1 = 0.1312004499419488073250102996e-01,
                          er6 = -0.1225156446376204440720569753e+01,
                          er7 = -0.4957589496572501915214079952e+00,
                          er8 = 0.1664377182454986536961530415e+01,
                          er9 = -0.3503288487499736816886487290e+00,
                          er10 = 0.3341791187130174790297318841e+00,
                          er11 = 0.8192320648511571246570742613e-01,
                          er12 = -0.2235530786388629525884427845e-01;
  static constexpr double a21 = 5.26001519587677318785587544488e-2,
                          a31 = 1.97250569845378994544595329183e-2,
                          a32 = 5.91751709536136983633785987549e-2,
                          a41 = 2.95875854768068491816892993775e-2,
                          a43 = 8.87627564304205475450678981324e-2,
                          a51 = 2.41365134159266685502369798665e-1,
                          a53 = -8.84549479328286085344864962717e-1,
                          a54 = 9.24834003261792003115737966543e-1,
                          a61 = 3.7037037037037037037037037037e-2,
                          a64 = 1.70828608729473871279604482173e-1,
                          a65 = 1.25467687566822425016691814123e-1, a71 = 3.7109375e-2,
                          a74 = 1.70252211019544039314978060272e-1,
                          a75 = 6.02165389804559606850219397283e-2, a76 = -1.7578125e-2;
  static constexpr double a81 = 3.70920001185047927108779319836e-2,
                          a84 = 1.70383925712239993810214054705e-1,
                          a85 = 1.07262030446373284651809199168e-1,
                          a86 = -1.53194377486244017527936158236e-2,
                          a87 = 8.27378916381402288758473766002e-3;
  static constexpr double a91 = 6.24110958716075717114429577812e-1,
                          a94 = -3.36089262944694129406857109825e0,
                          a95 = -8.68219346841726006818189891453e-1,
                          a96 = 2.75920996994467083049415600797e1,
                          a97 = 2.01540675504778934086186788979e1,
                          a98 = -4.34898841810699588477366255144e1;
  static constexpr double a101 = 4.77662536438264365890433908527e-1,
                          a104 = -2.48811461997166764192642586468e0,
                          a105 = -5.90290826836842996371446475743e-1,
                          a106 = 2.12300514481811942347288949897e1,
                          a107 = 1.52792336328824235832596922938e1,
                          a108 = -3.32882109689848629194453265587e1,
                          a109 = -2.03312017085086261358222928593e-2;
  static constexpr double a111 = -9.3714243008598732571704021658e-1,
                          a114 = 5.18637242884406370830023853209e0,
                          a115 = 1.09143734899672957818500254654e0,
                          a116 = -8.14978701074692612513997267357e0,
                          a117 = -1.85200656599969598641566180701e1,
                          a118 = 2.27394870993505042818970056734e1,
                          a119 = 2.49360555267965238987089396762e0,
                          a1110 = -3.0467644718982195003823669022e0;
  static constexpr double a121 = 2.27331014751653820792359768449e0,
                          a124 = -1.05344954667372501984066689879e1,
                          a125 = -2.00087205822486249909675718444e0,
                          a126 = -1.79589318631187989172765950534e1,
                          a127 = 2.79488845294199600508499808837e1,
                          a128 = -2.85899827713502369474065508674e0,
                          a129 = -8.87285693353062954433549289258e0,
                          a1210 = 1.23605671757943030647266201528e1,
                          a1211 = 6.43392746015763530355970484046e-1;
};

// The stages of one DOP853 step: k1 = f(t, x) is an input (the previous accepted step's k13
// when it ends on the same smooth piece), k13 = f(t + h, x_next) an output (the dense
// output's slope at the step's end).
template <class State>
struct Dop853Stages {
  State k1, k2, k3, k4, k5, k6, k7, k8, k9, k10, k11, k12, k13;
  State x_stage, slope;  // where a stage is evaluated, and x_next's (kept: see Rk4Stages)
};

// DOP853: one trial step of size h from (t, x), with stages->k1 = f(t, x) given. Writes the
// eighth-order solution to *x_next, fills stages k2..k13, and returns the error norm of the
// dop853 code (the fifth-order estimate, scaled down where the third-order one is much
// smaller) on the double values, as Dopri5Step does. Twelve evaluations per step.
template <class System, class State, class Workspace, class Time>
double Dop853Step(const System& sys, const Time& t, const Time& h, const State& x,
                  Dop853Stages<State>* k, State* x_next, Workspace* ws, double rtol, double atol) {
  using D = Dop853Tableau;
  const double ts = Value(t) + 0.5 * Value(h);
  const int n = sys.MovingStates();
  const auto stage = [&](double c, const auto& increment, State* out) {
    Advance(x, h, increment, n, &k->x_stage);
    sys.Derivative(t + c * h, ts, k->x_stage, out, ws);
  };
  stage(D::c2, D::a21 * k->k1, &k->k2);
  stage(D::c3, D::a31 * k->k1 + D::a32 * k->k2, &k->k3);
  stage(D::c4, D::a41 * k->k1 + D::a43 * k->k3, &k->k4);
  stage(D::c5, D::a51 * k->k1 + D::a53 * k->k3 + D::a54 * k->k4, &k->k5);
  stage(D::c6, D::a61 * k->k1 + D::a64 * k->k4 + D::a65 * k->k5, &k->k6);
  stage(D::c7, D::a71 * k->k1 + D::a74 * k->k4 + D::a75 * k->k5 + D::a76 * k->k6, &k->k7);
  stage(D::c8, D::a81 * k->k1 + D::a84 * k->k4 + D::a85 * k->k5 + D::a86 * k->k6 + D::a87 * k->k7,
        &k->k8);
  stage(D::c9,
        D::a91 * k->k1 + D::a94 * k->k4 + D::a95 * k->k5 + D::a96 * k->k6 + D::a97 * k->k7 +
            D::a98 * k->k8,
        &k->k9);
  stage(D::c10,
        D::a101 * k->k1 + D::a104 * k->k4 + D::a105 * k->k5 + D::a106 * k->k6 + D::a107 * k->k7 +
            D::a108 * k->k8 + D::a109 * k->k9,
        &k->k10);
  stage(D::c11,
        D::a111 * k->k1 + D::a114 * k->k4 + D::a115 * k->k5 + D::a116 * k->k6 + D::a117 * k->k7 +
            D::a118 * k->k8 + D::a119 * k->k9 + D::a1110 * k->k10,
        &k->k11);
  stage(1.0,
        D::a121 * k->k1 + D::a124 * k->k4 + D::a125 * k->k5 + D::a126 * k->k6 + D::a127 * k->k7 +
            D::a128 * k->k8 + D::a129 * k->k9 + D::a1210 * k->k10 + D::a1211 * k->k11,
        &k->k12);
  State& slope = k->slope;
  slope.noalias() = D::b1 * k->k1 + D::b6 * k->k6 + D::b7 * k->k7 + D::b8 * k->k8 + D::b9 * k->k9 +
                    D::b10 * k->k10 + D::b11 * k->k11 + D::b12 * k->k12;
  Advance(x, h, slope, n, x_next);
  sys.Derivative(t + h, ts, *x_next, &k->k13, ws);
  // dop853's norm: |h| sum5 / sqrt(n (sum5 + 0.01 sum3)), on the double values.
  double sum3 = 0.0, sum5 = 0.0;
  for (int i = 0; i < n; ++i) {
    const double slope_i = Value(slope[i]);
    const double err3 = slope_i - D::bhh1 * Value(k->k1[i]) - D::bhh2 * Value(k->k9[i]) -
                        D::bhh3 * Value(k->k12[i]);
    const double err5 = D::er1 * Value(k->k1[i]) + D::er6 * Value(k->k6[i]) +
                        D::er7 * Value(k->k7[i]) + D::er8 * Value(k->k8[i]) +
                        D::er9 * Value(k->k9[i]) + D::er10 * Value(k->k10[i]) +
                        D::er11 * Value(k->k11[i]) + D::er12 * Value(k->k12[i]);
    const double scale =
        atol + rtol * std::max(std::abs(Value(x[i])), std::abs(Value((*x_next)[i])));
    sum3 += (err3 / scale) * (err3 / scale);
    sum5 += (err5 / scale) * (err5 / scale);
  }
  const double denominator = sum5 + 0.01 * sum3;
  const double norm = std::abs(Value(h)) * sum5 /
                      std::sqrt(static_cast<double>(n) * (denominator > 0.0 ? denominator : 1.0));
  return std::isfinite(norm) ? norm : std::numeric_limits<double>::infinity();
}

// DOP853's continuous extension of order 7 (Hairer, Norsett & Wanner's dop853 code, dense
// output): three more stages k14..k16 at t + c h (c = 0.1, 0.2, 7/9) on top of an accepted
// step's k1..k13, then a polynomial in theta per component. Built only for steps that have
// an instant to observe; the three evaluations use the caller's workspace.
template <class State>
class Dop853DenseOutput {
 public:
  template <class System, class Workspace, class Time>
  Dop853DenseOutput(const System& sys, const Time& t, const Time& h, const State& x,
                    const State& x_next, const Dop853Stages<State>& k, Workspace* ws) {
    constexpr double c14 = 0.1, c15 = 0.2, c16 = 0.777777777777777777777777777778e+00;
    constexpr double a141 = 5.61675022830479523392909219681e-2,
                     a147 = 2.53500210216624811088794765333e-1,
                     a148 = -2.46239037470802489917441475441e-1,
                     a149 = -1.24191423263816360469010140626e-1,
                     a1410 = 1.5329179827876569731206322685e-1,
                     a1411 = 8.20105229563468988491666602057e-3,
                     a1412 = 7.56789766054569976138603589584e-3, a1413 = -8.298e-3;
    constexpr double a151 = 3.18346481635021405060768473261e-2,
                     a156 = 2.83009096723667755288322961402e-2,
                     a157 = 5.35419883074385676223797384372e-2,
                     a158 = -5.49237485713909884646569340306e-2,
                     a1511 = -1.08347328697249322858509316994e-4,
                     a1512 = 3.82571090835658412954920192323e-4,
                     a1513 = -3.40465008687404560802977114492e-4,
                     a1514 = 1.41312443674632500278074618366e-1;
    constexpr double a161 = -4.28896301583791923408573538692e-1,
                     a166 = -4.69762141536116384314449447206e0,
                     a167 = 7.68342119606259904184240953878e0,
                     a168 = 4.06898981839711007970213554331e0,
                     a169 = 3.56727187455281109270669543021e-1,
                     a1613 = -1.39902416515901462129418009734e-3,
                     a1614 = 2.9475147891527723389556272149e0,
                     a1615 = -9.15095847217987001081870187138e0;
    const double ts = Value(t) + 0.5 * Value(h);
    State k14, k15, k16;
    sys.Derivative(t + c14 * h, ts,
                   State(x + h * (a141 * k.k1 + a147 * k.k7 + a148 * k.k8 + a149 * k.k9 +
                                  a1410 * k.k10 + a1411 * k.k11 + a1412 * k.k12 + a1413 * k.k13)),
                   &k14, ws);
    sys.Derivative(t + c15 * h, ts,
                   State(x + h * (a151 * k.k1 + a156 * k.k6 + a157 * k.k7 + a158 * k.k8 +
                                  a1511 * k.k11 + a1512 * k.k12 + a1513 * k.k13 + a1514 * k14)),
                   &k15, ws);
    sys.Derivative(t + c16 * h, ts,
                   State(x + h * (a161 * k.k1 + a166 * k.k6 + a167 * k.k7 + a168 * k.k8 +
                                  a169 * k.k9 + a1613 * k.k13 + a1614 * k14 + a1615 * k15)),
                   &k16, ws);
    r1_ = x;
    r2_ = x_next - x;
    r3_ = h * k.k1 - r2_;
    r4_ = r2_ - h * k.k13 - r3_;
    r5_ =
        h *
        (-0.84289382761090128651353491142e+01 * k.k1 + 0.56671495351937776962531783590e+00 * k.k6 -
         0.30689499459498916912797304727e+01 * k.k7 + 0.23846676565120698287728149680e+01 * k.k8 +
         0.21170345824450282767155149946e+01 * k.k9 - 0.87139158377797299206789907490e+00 * k.k10 +
         0.22404374302607882758541771650e+01 * k.k11 + 0.63157877876946881815570249290e+00 * k.k12 -
         0.88990336451333310820698117400e-01 * k.k13 + 0.18148505520854727256656404962e+02 * k14 -
         0.91946323924783554000451984436e+01 * k15 - 0.44360363875948939664310572000e+01 * k16);
    r6_ =
        h *
        (0.10427508642579134603413151009e+02 * k.k1 + 0.24228349177525818288430175319e+03 * k.k6 +
         0.16520045171727028198505394887e+03 * k.k7 - 0.37454675472269020279518312152e+03 * k.k8 -
         0.22113666853125306036270938578e+02 * k.k9 + 0.77334326684722638389603898808e+01 * k.k10 -
         0.30674084731089398182061213626e+02 * k.k11 - 0.93321305264302278729567221706e+01 * k.k12 +
         0.15697238121770843886131091075e+02 * k.k13 - 0.31139403219565177677282850411e+02 * k14 -
         0.93529243588444783865713862664e+01 * k15 + 0.35816841486394083752465898540e+02 * k16);
    r7_ =
        h *
        (0.19985053242002433820987653617e+02 * k.k1 - 0.38703730874935176555105901742e+03 * k.k6 -
         0.18917813819516756882830838328e+03 * k.k7 + 0.52780815920542364900561016686e+03 * k.k8 -
         0.11573902539959630126141871134e+02 * k.k9 + 0.68812326946963000169666922661e+01 * k.k10 -
         0.10006050966910838403183860980e+01 * k.k11 + 0.77771377980534432092869265740e+00 * k.k12 -
         0.27782057523535084065932004339e+01 * k.k13 - 0.60196695231264120758267380846e+02 * k14 +
         0.84320405506677161018159903784e+02 * k15 + 0.11992291136182789328035130030e+02 * k16);
    r8_ =
        h *
        (-0.25693933462703749003312586129e+02 * k.k1 - 0.15418974869023643374053993627e+03 * k.k6 -
         0.23152937917604549567536039109e+03 * k.k7 + 0.35763911791061412378285349910e+03 * k.k8 +
         0.93405324183624310003907691704e+02 * k.k9 - 0.37458323136451633156875139351e+02 * k.k10 +
         0.10409964950896230045147246184e+03 * k.k11 + 0.29840293426660503123344363579e+02 * k.k12 -
         0.43533456590011143754432175058e+02 * k.k13 + 0.96324553959188282948394950600e+02 * k14 -
         0.39177261675615439165231486172e+02 * k15 - 0.14972683625798562581422125276e+03 * k16);
  }

  // The state at t + theta h, theta in [0, 1].
  State At(double theta) const {
    using S = typename State::Scalar;
    const S s(theta), s1(1.0 - theta);
    return r1_ + s * (r2_ + s1 * (r3_ + s * (r4_ + s1 * (r5_ + s * (r6_ + s1 * (r7_ + s * r8_))))));
  }

 private:
  State r1_, r2_, r3_, r4_, r5_, r6_, r7_, r8_;
};

// The quintic through y, y' and y'' at both ends of a step from t to t + h, at t + theta h,
// theta in [0, 1]: error O(h^6), and it reproduces every polynomial of degree 5. The
// derivatives are per unit time; h is a double or a T (a step whose length moves with a
// parameter).
template <class S, int N>
class QuinticHermite {
 public:
  using Vector = Eigen::Matrix<S, N, 1>;
  template <class Time>
  QuinticHermite(const Vector& y0, const Vector& dy0, const Vector& ddy0, const Vector& y1,
                 const Vector& dy1, const Vector& ddy1, const Time& h)
      : y0_(y0),
        y1_(y1),
        hdy0_(S(h) * dy0),
        hdy1_(S(h) * dy1),
        h2ddy0_(S(h) * S(h) * ddy0),
        h2ddy1_(S(h) * S(h) * ddy1) {}

  Vector At(double theta) const {
    const double t2 = theta * theta, t3 = t2 * theta, t4 = t3 * theta, t5 = t4 * theta;
    const double to_y1 = 10 * t3 - 15 * t4 + 6 * t5;
    return S(1 - to_y1) * y0_ + S(theta - 6 * t3 + 8 * t4 - 3 * t5) * hdy0_ +
           S(0.5 * (t2 - 3 * t3 + 3 * t4 - t5)) * h2ddy0_ + S(to_y1) * y1_ +
           S(-4 * t3 + 7 * t4 - 3 * t5) * hdy1_ + S(0.5 * (t3 - 2 * t4 + t5)) * h2ddy1_;
  }

 private:
  Vector y0_, y1_, hdy0_, hdy1_, h2ddy0_, h2ddy1_;
};

// Step-size control of an embedded pair: the PI controller of Hairer & Wanner (Solving ODEs
// I, sec. II.4, and IV.2 for the stabilization), h_new = h * 0.9 * err^-(exponent) *
// err_previous^beta, clamped to [min_factor, max_factor] x h, and no growth right after a
// rejection. Their DOPRI5 code's settings for dopri5 (exponent 0.2 - 0.75 beta, beta = 0.04:
// the I controller rejects every other step where stability rather than accuracy limits the
// step, a stiff closed-loop pole, and the proportional part damps that oscillation), their
// DOP853 code's for dop853 (exponent 1/8, beta = 0, factors [0.333, 6]).
class StepSizeControl {
 public:
  static StepSizeControl Dopri5() { return StepSizeControl(0.2, 0.04, 0.75, 0.2, 10.0); }
  static StepSizeControl Dop853() { return StepSizeControl(1.0 / 8.0, 0.0, 0.2, 0.333, 6.0); }

  // The step an accepted trial of size h with error norm err asks for on its own, without
  // the controller's memory: h * 0.9 * err^(-1/order), clamped (the elementary controller of
  // sec. II.4). Its fixed point is err = 0.9^order (0.59 for dopri5): a size that a trial
  // repeated on the same solution accepts with margin, and that grows back after a small err.
  double Elementary(double h, double err) const {
    return h * std::clamp(kSafety * std::pow(std::max(err, kMinErr), -order_exponent_), min_factor_,
                          max_factor_);
  }

  // The next step after a trial of size h with error norm err (accepted when err <= 1).
  double Next(double h, double err, bool accepted) {
    const double fac = std::pow(std::max(err, kMinErr), -exponent_);
    if (!accepted) {
      last_rejected_ = true;
      return h * std::max(min_factor_, kSafety * fac);
    }
    double grow =
        std::clamp(kSafety * fac * std::pow(err_previous_, beta_), min_factor_, max_factor_);
    if (last_rejected_) grow = std::min(grow, 1.0);
    err_previous_ = std::max(err, 1e-4);
    last_rejected_ = false;
    return h * grow;
  }

 private:
  StepSizeControl(double order_exponent, double beta, double beta_weight, double min_factor,
                  double max_factor)
      : order_exponent_(order_exponent),
        exponent_(order_exponent - beta_weight * beta),
        beta_(beta),
        min_factor_(min_factor),
        max_factor_(max_factor) {}

  // Hairer & Wanner's safety factor; an error norm below kMinErr counts as kMinErr (no
  // division by zero after an exact step).
  static constexpr double kSafety = 0.9, kMinErr = 1e-10;
  double order_exponent_, exponent_, beta_, min_factor_, max_factor_;
  double err_previous_ = 1e-4;
  bool last_rejected_ = false;
};

}  // namespace tiltopt
