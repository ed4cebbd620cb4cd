#pragma once
/// @file The component base (paper 000 §II, Figs 2-3: one RT component per box of the
/// cell's data flow, here talking over LCM).
///
/// Contract, so that one process on memq:// and many processes in lockstep give the same
/// messages: message handlers only record what arrived; a component publishes only from
/// on_tick(). A message published at tick k is therefore seen by every handler before
/// any on_tick of tick k + 1, whatever the transport.

#include <cstdint>
#include <string>

#include "bus/bus.h"

namespace hrc::bus {

/// One box of the data flow: a name, a start hook, a periodic tick and message handlers
/// (subscribed in on_start).
class Component {
 public:
  /// @p name is the component's name on the bus (lockstep acks, logs).
  explicit Component(std::string name) : name_(std::move(name)) {}
  virtual ~Component() = default;
  Component(const Component&) = delete;
  Component& operator=(const Component&) = delete;

  /// The component's name.
  const std::string& name() const { return name_; }

  /// The run this component belongs to (the lockstep run id; 0 in a one-process run).
  /// Set by the process before the first tick; what it sends is stamped with it and
  /// what it takes orders from must carry it.
  int64_t run_id() const { return run_id_; }
  void set_run_id(int64_t id) { run_id_ = id; }

  /// Subscribes the handlers and keeps @p bus for publishing; called once before the
  /// first tick at @p utime [us].
  virtual void on_start(Bus& bus, int64_t utime) = 0;

  /// Advances the component to simulated or wall time @p utime [us] and publishes its
  /// output. Ticks arrive with increasing utime.
  virtual void on_tick(int64_t utime) = 0;

  /// This process was started again mid-run (killed and restarted) and joins at the tick
  /// of @p utime [us], after on_start: the component moves its clock there, as if it had
  /// started then. Default: nothing to move.
  virtual void on_join(int64_t utime) { (void)utime; }

  /// The run ends at @p utime [us] (after the last tick); nothing is published here.
  virtual void on_stop(int64_t utime) { (void)utime; }

 private:
  std::string name_;
  int64_t run_id_ = 0;
};

}  // namespace hrc::bus
