// The server's session table: which sessions are open and, per session, which connection holds
// each slot and for which participant, and the session's name for log lines. Fixed size
// (max_sessions x max_participants), allocated once; every lookup is a bounded scan (a session has
// at most 255 slots). Part of facecast::server (not a public header).
//
// Thread-safety: none; one owner (the server thread).
#pragma once

#include <cstdint>
#include <cstdio>
#include <vector>

#include "facecast/protocol/token.h"

namespace facecast::server {

class SessionTable {
 public:
  SessionTable(int max_sessions, int max_participants)
      : max_participants_(max_participants),
        sessions_(static_cast<std::size_t>(max_sessions)),
        slots_(static_cast<std::size_t>(max_sessions) *
               static_cast<std::size_t>(max_participants)) {}

  // The open session with this id, or -1.
  int Find(std::uint64_t id) const {
    for (std::size_t i = 0; i < sessions_.size(); ++i) {
      if (sessions_[i].open && sessions_[i].id == id) return static_cast<int>(i);
    }
    return -1;
  }
  bool HasFree() const { return FirstFree() >= 0; }
  // Opens an empty session with this id; -1 when the table is full. (Find() first: ids are unique.)
  // `name` comes from a layout-2 token (empty from a layout-1 one).
  int Open(std::uint64_t id, const protocol::SessionName& name = {}) {
    const int s = FirstFree();
    if (s < 0) return -1;
    sessions_[static_cast<std::size_t>(s)] = {true, id, 0, name};
    for (int slot = 0; slot < max_participants_; ++slot) At(s, slot) = {};
    return s;
  }
  // A session opened by a layout-1 token learns its name from the first layout-2 token that joins.
  void LearnName(int s, const protocol::SessionName& name) {
    Session& session = sessions_[static_cast<std::size_t>(s)];
    if (session.name.empty()) session.name = name;
  }

  // How log lines name session `s`: "'standup' (f4346864bee512ed)", the name escaped
  // (protocol::EscapeSessionName) and the id the metrics and the directory know it by; only the id
  // while no member's token carried the name. No allocation.
  struct Label {
    char text[protocol::kEscapedSessionNameBytes + 24];
  };
  Label label(int s) const {
    const Session& session = sessions_[static_cast<std::size_t>(s)];
    Label l;
    const auto id = static_cast<unsigned long long>(session.id);
    if (session.name.empty()) {
      std::snprintf(l.text, sizeof l.text, "%016llx", id);
    } else {
      char escaped[protocol::kEscapedSessionNameBytes];
      std::snprintf(l.text, sizeof l.text, "'%s' (%016llx)",
                    protocol::EscapeSessionName(session.name.view(), escaped), id);
    }
    return l;
  }
  void CloseIfEmpty(int s) {
    if (sessions_[static_cast<std::size_t>(s)].members == 0)
      sessions_[static_cast<std::size_t>(s)].open = false;
  }
  // The connection of `participant` in session `s`, or -1.
  int FindMember(int s, std::uint32_t participant) const {
    for (int slot = 0; slot < max_participants_; ++slot) {
      const Slot& m = At(s, slot);
      if (m.connection >= 0 && m.participant == participant) return m.connection;
    }
    return -1;
  }
  // The lowest free slot of session `s`, or -1 when it is full.
  int FreeSlot(int s) const {
    for (int slot = 0; slot < max_participants_; ++slot) {
      if (At(s, slot).connection < 0) return slot;
    }
    return -1;
  }
  void Join(int s, int slot, int connection, std::uint32_t participant) {
    At(s, slot) = {connection, participant};
    ++sessions_[static_cast<std::size_t>(s)].members;
  }
  // Frees the slot; the session stays open (CloseIfEmpty() closes it) so its remaining members can
  // still be told.
  void Leave(int s, int slot) {
    At(s, slot) = {};
    --sessions_[static_cast<std::size_t>(s)].members;
  }

  // The connection in slot `slot` of session `s`, or -1.
  int connection(int s, int slot) const { return At(s, slot).connection; }
  int members(int s) const { return sessions_[static_cast<std::size_t>(s)].members; }
  std::uint64_t id(int s) const { return sessions_[static_cast<std::size_t>(s)].id; }
  bool open(int s) const { return sessions_[static_cast<std::size_t>(s)].open; }
  int open_count() const {
    int n = 0;
    for (const Session& s : sessions_) n += s.open;
    return n;
  }
  int max_participants() const { return max_participants_; }
  int capacity() const { return static_cast<int>(sessions_.size()); }  // Sessions it can hold.

 private:
  struct Session {
    bool open = false;
    std::uint64_t id = 0;
    int members = 0;
    protocol::SessionName name;  // Empty until a layout-2 token names it.
  };
  struct Slot {
    int connection = -1;
    std::uint32_t participant = 0;
  };
  int FirstFree() const {
    for (std::size_t i = 0; i < sessions_.size(); ++i) {
      if (!sessions_[i].open) return static_cast<int>(i);
    }
    return -1;
  }
  Slot& At(int s, int slot) {
    return slots_[static_cast<std::size_t>(s) * static_cast<std::size_t>(max_participants_) +
                  static_cast<std::size_t>(slot)];
  }
  const Slot& At(int s, int slot) const {
    return slots_[static_cast<std::size_t>(s) * static_cast<std::size_t>(max_participants_) +
                  static_cast<std::size_t>(slot)];
  }

  int max_participants_;
  std::vector<Session> sessions_;
  std::vector<Slot> slots_;
};

}  // namespace facecast::server
