#pragma once
// The domain-adaptation "closed gap" of ST3D/STAL3D tables: how much of the distance from the
// source-only model to the fully supervised target oracle a model covers, in percent:
//   100 * (ap_model - ap_source_only) / (ap_oracle - ap_source_only).

namespace stal3d::eval {

// Throws when the oracle equals the source-only AP (the gap is undefined).
double closed_gap(double ap_model, double ap_source_only, double ap_oracle);

}  // namespace stal3d::eval
