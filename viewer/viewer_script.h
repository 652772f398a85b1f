// Timed input actions for `softcam view --script FILE` (issue 6; docs/viewer.md).
//
// The format: UTF-8/ASCII text, one action per line, "TIME ACTION ARGS...". '#' starts a comment
// (to the end of the line); blank lines are skipped; tokens are separated by spaces or tabs.
// TIME is seconds from the start, a non-negative decimal number, never smaller than the previous
// line's. Coordinates are window pixels (x right, y down; |value| <= 10^6).
//
//   0.00  press 640 360          left button down at (640, 360): a drag starts (or an icon is clicked)
//   0.10  move 700 360           the drag moves
//   0.50  release 700 360        the drag ends
//   1.00  drag 100 200 -> 300 200   press, move and release at once (a map pan)
//   1.00  wheel 640 360 -2       wheel steps at (640, 360); > 0 zooms in, fractions allowed (|steps| <= 1000)
//   1.50  dblclick left 640 360  zoom in x2 about (640, 360); "dblclick right X Y" or
//                                "dblclick left X Y shift" zoom out
//   2.00  key T                  press and release a key; "key shift+E"
//   2.00  keydown Right          press (and hold) a key; "keydown shift+E", "keydown + repeat"
//   2.50  keyup Right            release it
//   2.50  icon pan               click an icon: pan | tone | lens
//   3.00  resize 1024 768        the window's drawable size (1..65536)
//   3.00  focuslost              the window lost focus (drags and holds end)
//   4.00  tick                   nothing happens, but time runs to 4.00: the script lasts that long
//
// Key names: Left Right Up Down + - KP+ KP- Home T E K L H I ? V F Esc (letters in either case;
// also plus, minus, kp_plus, kp_minus, question, escape).
//
// Time in the state comes only from the player: before each action the state gets a Tick up to
// the action's time, and AdvanceTo(t) ends with a Tick up to t. Several actions at one time are
// applied in file order with no time between them.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "viewer/viewer_state.h"

namespace softcam::viewer {

struct ScriptEntry {
    double time = 0;  ///< seconds from the start
    Action action;
    int line = 0;     ///< 1-based line in the file
};

struct Script {
    std::string name;
    std::vector<ScriptEntry> entries;
    /// The last line's time (0 for an empty script).
    double EndTime() const { return entries.empty() ? 0.0 : entries.back().time; }
};

/// Parses a script. Bad lines throw one UsageError that lists each of them (the first 20) as
/// "NAME:LINE: what is wrong (the line)", one per line of the message. Never crashes on any bytes.
Script ParseScript(std::string_view text, const std::string& name = "script");
/// Reads and parses a file: IoError if it cannot be read, UsageError for a file over 16 MiB or bad lines.
Script LoadScript(const std::string& path);

/// Replays a script into a ViewerState on the caller's clock (the front end's frame times, or
/// k / fps for reproducible recordings).
class ScriptPlayer {
public:
    explicit ScriptPlayer(Script script) : script_(std::move(script)) {}
    /// Applies every entry with time <= t, each after a Tick up to its time, then a Tick up to t.
    /// A t before Now() does nothing. Returns the actions' effects, merged.
    Effects AdvanceTo(ViewerState& state, double t);
    /// Every entry applied and the clock at EndTime().
    bool Finished() const { return next_ >= script_.entries.size() && now_ >= script_.EndTime(); }
    double Now() const { return now_; }
    const Script& GetScript() const { return script_; }

private:
    Script script_;
    size_t next_ = 0;
    double now_ = 0;
};

}  // namespace softcam::viewer
