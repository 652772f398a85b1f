#include <doctest/doctest.h>

#include <fstream>
#include <random>
#include <string>

#include "core/error.h"
#include "tests/test_util.h"
#include "viewer/viewer_script.h"

using namespace softcam;
using namespace softcam::viewer;

namespace {

// The example of viewer/viewer_script.h and docs/viewer.md.
const char* kDocumented = R"(# a demo
0.00  press 640 360
0.10  move 700 360
0.50  release 700 360
1.00  drag 100 200 -> 300 200
1.00  wheel 640 360 -2
1.50  dblclick left 640 360
1.60  dblclick right 640 360
1.70  dblclick left 640 360 shift
2.00  key T
2.00  key shift+E
2.00  keydown Right
2.50  keyup Right
2.50  icon pan
3.00  resize 1024 768
3.00  focuslost
3.10  keydown + repeat
	3.2	key kp-	# tabs and a trailing comment
4.00  tick
)";

ViewerConfig Config() {
    ViewerConfig config;
    config.input = InputMapping::Spherical(1 << 16, 1 << 15);
    config.home = ViewSpec::Parse("lens=auto,fov=90");
    return config;
}

std::string ErrorOf(const std::string& text) {
    try {
        ParseScript(text, "demo.txt");
    } catch (const UsageError& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST_CASE("ParseScript reads the documented format") {
    const Script script = ParseScript(kDocumented, "demo.txt");
    CHECK(script.entries.size() == 23);
    CHECK(script.EndTime() == 4.0);
    CHECK(std::get<DragStart>(script.entries[0].action).x == 640);
    CHECK(script.entries[0].line == 2);
    CHECK(script.entries[1].time == 0.1);
    // drag -> press, move, release at one time and line
    CHECK(std::holds_alternative<DragStart>(script.entries[3].action));
    CHECK(std::get<DragMove>(script.entries[4].action).x == 300);
    CHECK(std::holds_alternative<DragEnd>(script.entries[5].action));
    CHECK(script.entries[5].line == 5);
    CHECK(std::get<Wheel>(script.entries[6].action).steps == -2);
    CHECK(std::get<DoubleClick>(script.entries[8].action).button == MouseButton::Right);
    CHECK(std::get<DoubleClick>(script.entries[9].action).shift);
    CHECK(std::get<KeyDown>(script.entries[10].action).key == Key::T);
    CHECK(std::holds_alternative<KeyUp>(script.entries[11].action));
    CHECK(std::get<KeyDown>(script.entries[12].action).shift);
    CHECK(std::get<IconClick>(script.entries[16].action).icon == Icon::PanMode);
    CHECK(std::get<Resize>(script.entries[17].action).width == 1024);
    CHECK(std::holds_alternative<FocusLost>(script.entries[18].action));
    CHECK(std::get<KeyDown>(script.entries[19].action).repeat);
    CHECK(std::get<KeyDown>(script.entries[20].action).key == Key::KeypadMinus);
    CHECK(script.entries[20].line == 18);
    CHECK(std::holds_alternative<Tick>(script.entries[22].action));
    // CRLF line ends and no final newline.
    CHECK(ParseScript("0 key T\r\n1 key L").entries.size() == 4);
    CHECK(ParseScript("").entries.empty());
    CHECK(ParseScript("# nothing\n\n   \n").entries.empty());
}

TEST_CASE("Every action's ToString parses back to the same action") {
    const Script script = ParseScript(kDocumented);
    std::string text;
    for (const ScriptEntry& e : script.entries) {
        if (!std::holds_alternative<Tick>(e.action)) text += std::to_string(e.time) + " " + ToString(e.action) + "\n";
    }
    const Script back = ParseScript(text);
    REQUIRE(back.entries.size() == script.entries.size() - 1);  // the tick
    for (size_t i = 0; i + 1 < script.entries.size(); ++i)
        CHECK(ToString(back.entries[i].action) == ToString(script.entries[i].action));
}

TEST_CASE("ParseScript rejects bad lines with their line numbers") {
    struct Bad {
        const char* line;
        const char* why;
    };
    const Bad bad[] = {
        {"x key T", "the time 'x'"},
        {"-1 key T", "the time '-1'"},
        {"nan key T", "the time 'nan'"},
        {"1.0", "an action must follow"},
        {"1.0 zoom 3", "unknown action 'zoom'"},
        {"1.0 key Q", "unknown key 'Q'"},
        {"1.0 key", "too few arguments"},
        {"1.0 key T T", "too many arguments"},
        {"1.0 wheel 1 2", "too few arguments"},
        {"1.0 wheel 1 2 x", "steps 'x'"},
        {"1.0 wheel 1 2 5000", "steps '5000'"},
        {"1.0 press 1e7 0", "x '1e7'"},
        {"1.0 drag 1 2 3 4 5", "expected '->'"},
        {"1.0 dblclick middle 1 2", "button 'middle'"},
        {"1.0 dblclick left 1 2 ctrl", "expected 'shift'"},
        {"1.0 icon zoom", "unknown icon 'zoom'"},
        {"1.0 resize 0 100", "size '0'"},
        {"1.0 resize 10.5 100", "size '10.5'"},
        {"1.0 tick 3", "too many arguments"},
        {"1.0 keydown T again", "expected 'repeat'"},
    };
    for (const Bad& b : bad) {
        CAPTURE(b.line);
        const std::string text = "0.5 key T\n# comment\n" + std::string(b.line) + "\n2 key L\n";
        const std::string error = ErrorOf(text);
        CHECK(error.find("demo.txt:3: ") == 0);
        CHECK(error.find(b.why) != std::string::npos);
        CHECK(error.find('\n') == std::string::npos);  // only the one bad line
    }
    // Times must not decrease; every bad line is reported, in order.
    const std::string error = ErrorOf("2 key T\n1 key L\n3 key Q\n4 key T\n");
    CHECK(error.find("demo.txt:2: the time 1 is before") == 0);
    CHECK(error.find("\ndemo.txt:3: unknown key 'Q'") != std::string::npos);
    CHECK(error.find("demo.txt:4") == std::string::npos);
    // Many bad lines: the first 20 and a count.
    std::string many;
    for (int i = 0; i < 50; ++i) many += "bad\n";
    const std::string manyError = ErrorOf(many);
    CHECK(manyError.find("demo.txt:20:") != std::string::npos);
    CHECK(manyError.find("demo.txt:21:") == std::string::npos);
    CHECK(manyError.find("and 30 more bad lines") != std::string::npos);
}

TEST_CASE("ParseScript never crashes on random bytes") {
    std::mt19937_64 rng(5);
    const std::string alphabet = "0123456789.- \t\n#>keywhlpressmovdrag+?EeTLx\r";
    for (int i = 0; i < 2000; ++i) {
        std::string text;
        const int n = static_cast<int>(rng() % 200);
        for (int k = 0; k < n; ++k) {
            text += (rng() % 4 == 0) ? static_cast<char>(rng() % 256) : alphabet[rng() % alphabet.size()];
        }
        try {
            const Script script = ParseScript(text);
            ViewerState state(Config());
            ScriptPlayer player(script);
            player.AdvanceTo(state, script.EndTime() + 1);
            CHECK(player.Finished());
        } catch (const UsageError&) {
        }
    }
}

TEST_CASE("LoadScript reads a file and names it in errors") {
    const std::string dir = test::FreshDir("viewer_script");
    const std::string good = dir + "/good.txt", bad = dir + "/bad.txt";
    std::ofstream(good) << kDocumented;
    std::ofstream(bad) << "0 key T\n0.5 key Z\n";
    CHECK(LoadScript(good).entries.size() == 23);
    CHECK_THROWS_WITH_AS(LoadScript(bad), doctest::Contains((bad + ":2: unknown key 'Z'").c_str()), UsageError);
    CHECK_THROWS_AS(LoadScript(dir + "/missing.txt"), IoError);
}

TEST_CASE("ScriptPlayer ticks the state to each action's time") {
    // A camera-pan drag held from 1.0 s to 3.0 s at an offset of W/4 turns by 2 s x fov / 2 / s.
    ViewerConfig config = Config();
    config.panMode = PanMode::Camera;
    config.home = ViewSpec::Parse("lens=perspective,fov=40,yaw=0,pitch=0");
    const Script script = ParseScript("1.0 press 640 360\n1.0 move 960 360\n3.0 release 960 360\n5 tick\n");
    for (const double fps : {30.0, 60.0, 7.0}) {
        CAPTURE(fps);
        ViewerState state(config);
        ScriptPlayer player(script);
        int frames = 0;
        while (!player.Finished()) {
            ++frames;
            player.AdvanceTo(state, frames / fps);
        }
        CHECK(player.Now() >= 5.0);
        CHECK(state.Spec().yaw == doctest::Approx(40.0).epsilon(1e-9));
        CHECK_FALSE(state.Dragging());
    }
    // Effects come back: V prints, Esc quits.
    ViewerState state(Config());
    ScriptPlayer player(ParseScript("0.5 key V\n1 key Esc\n"));
    Effects effects = player.AdvanceTo(state, 0.75);
    REQUIRE(effects.printed.size() == 1);
    CHECK(effects.printed[0] == state.ViewString());
    CHECK_FALSE(effects.quit);
    effects = player.AdvanceTo(state, 1.0);
    CHECK(effects.quit);
    CHECK(player.Finished());
    CHECK(player.AdvanceTo(state, 0.2).printed.empty());  // the past: nothing
}

TEST_CASE("resize takes an optional pixel density, 1 to 8") {
    const Script script = ParseScript("0 resize 640 360\n1 resize 640 360 2\n2 resize 800 600 1.5\n");
    REQUIRE(script.entries.size() == 3);
    CHECK(std::get<Resize>(script.entries[0].action).uiScale == 0);
    CHECK(std::get<Resize>(script.entries[1].action).uiScale == 2);
    CHECK(std::get<Resize>(script.entries[2].action).uiScale == 1.5);
    for (const char* bad : {"0 resize 640 360 0.5", "0 resize 640 360 9", "0 resize 640 360 x", "0 resize 640 360 2 3"}) {
        CAPTURE(bad);
        CHECK_THROWS_AS(ParseScript(bad), UsageError);
    }
}
