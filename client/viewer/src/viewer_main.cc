// facecast-viewer: shows glTF avatars driven by the 28 channels, from a coefficient CSV, pinned
// values, or (with --server) a live session. See client/viewer/README.md. The application itself
// is viewer_app.h; this file is its command line and signals.
#include <signal.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "facecast/shared/cli.h"
#include "facecast/shared/flags.h"
#include "facecast/viewer/viewer_settings.h"
#include "viewer_app.h"

namespace fv = facecast::viewer;
using facecast::Result;

namespace {

static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler stores to it");
std::atomic<bool> g_stop{false};

// FACECAST_AVATAR_DIR, or the project's own avatars.
std::filesystem::path AvatarDir() {
  const char* env = std::getenv("FACECAST_AVATAR_DIR");
  return env && *env ? std::filesystem::path(env)
                     : std::filesystem::path(FACECAST_DEFAULT_AVATAR_DIR);
}

std::vector<std::string> DefaultAvatars() {
  const std::filesystem::path dir = AvatarDir();
  std::vector<std::string> found;
  for (const char* name : {"facecast_face_a.glb", "facecast_face_b.glb"}) {
    if (std::filesystem::exists(dir / name)) found.push_back((dir / name).string());
  }
  return found;
}

// The flags into `options` (the viewer's own) and `engine` (the live session's timers and jitter
// buffer); nullopt, or the exit code (--help, a bad flag).
std::optional<int> ParseViewerFlags(int argc, char** argv, fv::ViewerOptions* options,
                                    facecast::client::EngineOptions* engine) {
  facecast::FlagParser flags(
      "facecast-viewer",
      "[--server HOST:PORT --token FILE | --token-url URL --participant N] [--avatar FILE.glb ...] "
      "[--map MAP.json] [--play "
      "COEFFS.csv] "
      "[--set name=value ...] [--size WxH] [--frames N] [--screenshot OUT.png] "
      "[--contact-sheet OUT.png]",
      "Shows glTF avatars driven by Facecast's 28 face channels: from a coefficient CSV (--play), "
      "pinned values\n"
      "(--set), or a live session (--server). Headless: run under xvfb-run -a with --frames and "
      "--screenshot.\n"
      "Mouse: left-drag orbits, right/middle-drag pans, wheel zooms. Keys: Esc/Q quit, R reset "
      "camera,\n"
      "E procedural eyes on/off, M GPU/CPU morphing, Space pause. Details: "
      "client/viewer/README.md.");
  flags.AddString("server", &options->server, "HOST:PORT",
                  "rendezvous server of a live session (needs --token)");
  flags.AddString("token", &options->token, "FILE", "connect token file for --server");
  flags.AddString("token-url", &options->token_url, "URL",
                  "instead of --server/--token: fetch subscribe tokens from a token service, "
                  "http://HOST:PORT/v1/sessions/NAME/tokens (again by itself on failover)");
  flags.AddInt("participant", &options->participant, "ID",
               "with --token-url: the viewer's participant id in the session");
  flags.AddDouble("token-wait", &options->token_wait, "S",
                  "with --token-url: keep asking for the first token for up to S seconds while "
                  "the service cannot give one yet: no server registered, not listening, no "
                  "answer (default 10; 0: ask once)");
  flags.AddStringList(
      "avatar", &options->avatars, "FILE.glb",
      "avatars (.glb, .gltf or .vrm), one slot each; default: "
      "assets/face/facecast_face_{a,b}.glb;\n"
      "                              core glTF 2.0 plus EXT_meshopt_compression, "
      "KHR_mesh_quantization,\n"
      "                              KHR_draco_mesh_compression, EXT_texture_webp; "
      "KHR_texture_basisu (KTX2) loads\n"
      "                              without its texture. The log lists each file's extensions as "
      "used, approximated\n"
      "                              or ignored (client/viewer/README.md, \"glTF extensions\")");
  flags.AddString(
      "map", &options->map, "MAP.json",
      "retargeting map: morph-target and VRM expression rules (client/viewer/README.md)");
  flags.AddString("play", &options->play, "COEFFS.csv",
                  "play a `t` + `x.<channel>` coefficient CSV or an ARKit take (loops)");
  flags.AddStringList("set", &options->sets, "name=value",
                      "pin a channel, e.g. --set jawOpen=1 (repeatable)");
  flags.AddString("size", &options->size, "WxH", "window size in pixels (default 1280x720)");
  flags.AddInt(
      "frames", &options->frames, "N",
      "render N frames, then exit (0: until closed); without --server on a fixed 1/fps clock");
  flags.AddString("screenshot", &options->screenshot, "OUT.png",
                  "write the last of --frames N frames as PNG");
  flags.AddString("morph", &options->morph, "gpu|cpu",
                  "where morph targets are blended (default gpu)");
  flags.AddBool("eyes", &options->eyes,
                "procedural blinks and saccades (the headset does not see the eyes)");
  flags.AddInt("seed", &options->seed, "N",
               "seed of the procedural eyes (avatar i uses N+i; default 1)");
  flags.AddString("head", &options->head, "YAW,PITCH,ROLL",
                  "pin the head pose, degrees (yaw + = turn left)");
  flags.AddString("camera", &options->camera, "YAW,PITCH", "initial orbit angles, degrees");
  flags.AddStringList("label", &options->labels, "TEXT",
                      "labels of the avatars without --server (default: file names)");
  flags.AddDouble("fps", &options->fps, "RATE",
                  "frames per second: the fixed clock of --frames without --server, else the pace "
                  "(default 60)");
  flags.AddDouble("start", &options->start, "SECONDS",
                  "playback time of the first frame (default 0)");
  flags.AddInt("msaa", &options->msaa, "N",
               "multisample anti-aliasing samples (default 4, 0 = off)");
  flags.AddBool("no-loop", &options->no_loop, "hold the last CSV row instead of looping");
  flags.AddBool("stats", &options->stats,
                "per participant, under its label and once a second on stderr: latency, jitter "
                "buffer, loss, confidence and health (upper face off, mouth or lips lost)");
  flags.AddString("contact-sheet", &options->contact_sheet, "OUT.png",
                  "write the avatar (the first --avatar, or the default a) neutral and at each of "
                  "the 28\n"
                  "                              channels at weight 1, one labelled tile each, as "
                  "one PNG, then exit");
  flags.AddInt("tile", &options->tile, "PX", "--contact-sheet tile size (default 200)");
  flags.AddBool("hidden", &options->hidden,
                "do not show the window (still needs a display, e.g. Xvfb)");
  engine->Register(&flags);
  facecast::PrefixedOptions buffer("buffer-", &flags);
  engine->jitter.Register(&buffer);
  flags.AddLogLevel();
  if (auto exit = flags.Parse(argc, argv)) return exit;
  if (!options->token_url.empty()) {
    if (!options->token.empty() || !options->server.empty() || options->participant < 1 ||
        options->participant > 0xffffffffll) {
      std::fprintf(stderr,
                   "facecast-viewer: --token-url goes with --participant N (1..4294967295), "
                   "without --server/--token (see --help)\n");
      return 2;
    }
  } else if (options->server.empty() != options->token.empty()) {
    std::fprintf(stderr, "facecast-viewer: --server and --token go together (see --help)\n");
    return 2;
  } else if (flags.Given("participant") || flags.Given("token-wait")) {
    std::fprintf(stderr, "facecast-viewer: --participant and --token-wait go with --token-url\n");
    return 2;
  }
  return std::nullopt;
}

}  // namespace

int main(int argc, char** argv) {
  fv::ViewerOptions options;
  facecast::client::EngineOptions engine;
  if (auto exit = ParseViewerFlags(argc, argv, &options, &engine)) return *exit;
  Result<fv::ViewerSettings> settings =
      fv::ResolveViewerSettings(options, DefaultAvatars(), AvatarDir().string());
  if (!settings.ok()) {
    return facecast::Fail("facecast-viewer", settings.message());
  }
  Result<std::unique_ptr<fv::ViewerApp>> app = fv::ViewerApp::Create(*settings, engine);
  if (!app.ok()) {
    return facecast::Fail("facecast-viewer", app.message());
  }
  // SIGINT and SIGTERM end the loop: the session is left with a Disconnect (the others see
  // "left", not a timeout) and the viewer exits 0.
  struct sigaction action {};
  action.sa_handler = [](int) { g_stop.store(true); };
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  const int code = (*app)->Run(g_stop);
  app->reset();
  return code;
}
