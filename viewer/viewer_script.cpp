#include "viewer/viewer_script.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace softcam::viewer {

namespace {

constexpr size_t kMaxReportedErrors = 20;
constexpr uint64_t kMaxScriptBytes = 16u << 20;
constexpr double kMaxCoordinate = 1e6;
constexpr double kMaxTime = 1e7;

struct LineError {
    std::string message;
};

// Printable form of a line for messages: control bytes as '?', cut at 80 characters.
std::string Quote(std::string_view line) {
    std::string out;
    for (char c : line.substr(0, 80)) out += (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) ? '?' : c;
    if (line.size() > 80) out += "...";
    return "'" + out + "'";
}

std::optional<double> ParseDouble(const std::string& token) {
    double v = 0;
    const char* begin = token.data();
    const char* end = begin + token.size();
    if (token.empty()) return std::nullopt;
    if (*begin == '+') ++begin;  // from_chars refuses a leading '+'
    const auto result = std::from_chars(begin, end, v);
    if (result.ec != std::errc() || result.ptr != end || !std::isfinite(v)) return std::nullopt;
    return v;
}

class LineParser {
public:
    LineParser(std::vector<std::string> tokens) : tokens_(std::move(tokens)) {}

    size_t Size() const { return tokens_.size(); }
    const std::string& Token(size_t i) const { return tokens_[i]; }

    double Coordinate(size_t i, const char* what) const {
        const auto v = ParseDouble(Arg(i, what));
        if (!v || std::fabs(*v) > kMaxCoordinate)
            throw LineError{std::string(what) + " '" + tokens_[i] + "' is not a number within +-10^6"};
        return *v;
    }
    const std::string& Arg(size_t i, const char* what) const {
        if (i >= tokens_.size()) throw LineError{std::string("missing ") + what};
        return tokens_[i];
    }
    void ExpectCount(size_t n, const char* usage) const {
        if (tokens_.size() != n)
            throw LineError{std::string(tokens_.size() < n ? "too few" : "too many") + " arguments (expected '" + usage + "')"};
    }

private:
    std::vector<std::string> tokens_;
};

KeyDown ParseKeyToken(const std::string& token) {
    KeyDown down;
    std::string name = token;
    const std::string prefix = "shift+";
    if (name.size() > prefix.size()) {
        std::string head = name.substr(0, prefix.size());
        for (char& c : head) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
        if (head == prefix) {
            down.shift = true;
            name = name.substr(prefix.size());
        }
    }
    const auto key = ParseKey(name);
    if (!key) {
        throw LineError{"unknown key '" + token +
                        "' (keys: Left Right Up Down + - KP+ KP- Home T E K L H I ? V F Esc, optionally shift+KEY)"};
    }
    down.key = *key;
    return down;
}

// The actions of one line (after the time).
std::vector<Action> ParseAction(const LineParser& p) {
    const std::string& verb = p.Token(1);
    if (verb == "press" || verb == "move" || verb == "release") {
        p.ExpectCount(4, (verb + " X Y").c_str());
        const double x = p.Coordinate(2, "x"), y = p.Coordinate(3, "y");
        if (verb == "press") return {DragStart{x, y}};
        if (verb == "move") return {DragMove{x, y}};
        return {DragEnd{x, y}};
    }
    if (verb == "drag") {
        p.ExpectCount(7, "drag X0 Y0 -> X1 Y1");
        if (p.Token(4) != "->") throw LineError{"expected '->' between the two points, got '" + p.Token(4) + "'"};
        const double x0 = p.Coordinate(2, "x0"), y0 = p.Coordinate(3, "y0");
        const double x1 = p.Coordinate(5, "x1"), y1 = p.Coordinate(6, "y1");
        return {DragStart{x0, y0}, DragMove{x1, y1}, DragEnd{x1, y1}};
    }
    if (verb == "wheel") {
        p.ExpectCount(5, "wheel X Y STEPS");
        const double x = p.Coordinate(2, "x"), y = p.Coordinate(3, "y");
        const auto steps = ParseDouble(p.Token(4));
        if (!steps || std::fabs(*steps) > 1000)
            throw LineError{"steps '" + p.Token(4) + "' is not a number within +-1000"};
        return {Wheel{x, y, *steps}};
    }
    if (verb == "dblclick") {
        if (p.Size() != 5 && p.Size() != 6) p.ExpectCount(5, "dblclick left|right X Y [shift]");
        DoubleClick click;
        const std::string& button = p.Token(2);
        if (button == "left") {
            click.button = MouseButton::Left;
        } else if (button == "right") {
            click.button = MouseButton::Right;
        } else {
            throw LineError{"button '" + button + "' is not left or right"};
        }
        click.x = p.Coordinate(3, "x");
        click.y = p.Coordinate(4, "y");
        if (p.Size() == 6) {
            if (p.Token(5) != "shift") throw LineError{"expected 'shift' or nothing after the position, got '" + p.Token(5) + "'"};
            click.shift = true;
        }
        return {click};
    }
    if (verb == "key") {
        p.ExpectCount(3, "key [shift+]NAME");
        const KeyDown down = ParseKeyToken(p.Token(2));
        return {down, KeyUp{down.key}};
    }
    if (verb == "keydown") {
        if (p.Size() != 3 && p.Size() != 4) p.ExpectCount(3, "keydown [shift+]NAME [repeat]");
        KeyDown down = ParseKeyToken(p.Token(2));
        if (p.Size() == 4) {
            if (p.Token(3) != "repeat") throw LineError{"expected 'repeat' or nothing after the key, got '" + p.Token(3) + "'"};
            down.repeat = true;
        }
        return {down};
    }
    if (verb == "keyup") {
        p.ExpectCount(3, "keyup NAME");
        return {KeyUp{ParseKeyToken(p.Token(2)).key}};
    }
    if (verb == "icon") {
        p.ExpectCount(3, "icon pan|tone|lens");
        const auto icon = ParseIcon(p.Token(2));
        if (!icon) throw LineError{"unknown icon '" + p.Token(2) + "' (icons: pan, tone, lens)"};
        return {IconClick{*icon}};
    }
    if (verb == "resize") {
        if (p.Size() != 5) p.ExpectCount(4, "resize W H [SCALE]");
        int size[2] = {0, 0};
        for (int i = 0; i < 2; ++i) {
            const std::string& token = p.Token(2 + i);
            const auto result = std::from_chars(token.data(), token.data() + token.size(), size[i]);
            if (result.ec != std::errc() || result.ptr != token.data() + token.size() || size[i] < 1 || size[i] > 65536)
                throw LineError{"size '" + token + "' is not an integer in 1..65536"};
        }
        double scale = 0;
        if (p.Size() == 5) {
            const auto v = ParseDouble(p.Token(4));
            if (!v || !(*v >= 1 && *v <= 8)) throw LineError{"scale '" + p.Token(4) + "' is not a number in 1..8"};
            scale = *v;
        }
        return {Resize{size[0], size[1], scale}};
    }
    if (verb == "tick" || verb == "focuslost") {
        p.ExpectCount(2, verb.c_str());
        if (verb == "tick") return {Tick{0}};
        return {FocusLost{}};
    }
    throw LineError{"unknown action '" + verb +
                    "' (actions: press, move, release, drag, wheel, dblclick, key, keydown, keyup, icon, resize, "
                    "focuslost, tick)"};
}

}  // namespace

Script ParseScript(std::string_view text, const std::string& name) {
    Script script;
    script.name = name;
    std::vector<std::string> errors;
    size_t errorCount = 0;
    double lastTime = 0;
    size_t lineStart = 0;
    for (int lineNumber = 1; lineStart <= text.size(); ++lineNumber) {
        size_t lineEnd = text.find('\n', lineStart);
        if (lineEnd == std::string_view::npos) lineEnd = text.size();
        std::string_view line = text.substr(lineStart, lineEnd - lineStart);
        lineStart = lineEnd + 1;
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        const std::string_view content = line.substr(0, line.find('#'));
        std::vector<std::string> tokens;
        std::string token;
        for (char c : content) {
            if (c == ' ' || c == '\t') {
                if (!token.empty()) tokens.push_back(std::move(token)), token.clear();
            } else {
                token += c;
            }
        }
        if (!token.empty()) tokens.push_back(std::move(token));
        if (tokens.empty()) {
            if (lineEnd == text.size()) break;
            continue;
        }
        try {
            const auto time = ParseDouble(tokens[0]);
            if (!time || *time < 0 || *time > kMaxTime)
                throw LineError{"the time '" + tokens[0] + "' is not a number of seconds in 0..10^7"};
            if (*time < lastTime)
                throw LineError{"the time " + tokens[0] + " is before the previous line's (times never decrease)"};
            if (tokens.size() < 2) throw LineError{"an action must follow the time"};
            const std::vector<Action> actions = ParseAction(LineParser(tokens));
            for (const Action& action : actions) script.entries.push_back(ScriptEntry{*time, action, lineNumber});
            lastTime = *time;
        } catch (const LineError& e) {
            if (++errorCount <= kMaxReportedErrors)
                errors.push_back(name + ":" + std::to_string(lineNumber) + ": " + e.message + " (" + Quote(line) + ")");
        }
        if (lineEnd == text.size()) break;
    }
    if (!errors.empty()) {
        std::string message;
        for (const std::string& e : errors) message += (message.empty() ? "" : "\n") + e;
        if (errorCount > errors.size())
            message += "\n" + name + ": and " + std::to_string(errorCount - errors.size()) + " more bad lines";
        throw UsageError(message);
    }
    return script;
}

Script LoadScript(const std::string& path) {
    std::ifstream file(path, std::ios::binary);
    if (!file) throw IoError("cannot open the script '" + path + "'");
    std::ostringstream text;
    char buffer[65536];
    uint64_t total = 0;
    while (file.read(buffer, sizeof buffer) || file.gcount() > 0) {
        total += static_cast<uint64_t>(file.gcount());
        if (total > kMaxScriptBytes) throw UsageError("the script '" + path + "' is over 16 MiB");
        text.write(buffer, file.gcount());
    }
    if (file.bad()) throw IoError("cannot read the script '" + path + "'");
    return ParseScript(text.str(), path);
}

Effects ScriptPlayer::AdvanceTo(ViewerState& state, double t) {
    Effects effects;
    if (!std::isfinite(t) || t < now_) return effects;
    while (next_ < script_.entries.size() && script_.entries[next_].time <= t) {
        const ScriptEntry& entry = script_.entries[next_++];
        if (entry.time > now_) {
            effects.Merge(state.Apply(Tick{entry.time - now_}));
            now_ = entry.time;
        }
        effects.Merge(state.Apply(entry.action));
    }
    if (t > now_) {
        effects.Merge(state.Apply(Tick{t - now_}));
        now_ = t;
    }
    return effects;
}

}  // namespace softcam::viewer
