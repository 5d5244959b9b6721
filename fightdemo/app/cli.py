"""The ``play`` and ``record`` commands (registered by ``fightdemo.cli``)."""

from __future__ import annotations

import argparse

from fightdemo import resources
from fightdemo.interrupt import keep
from fightdemo.net.link import DEFAULT_PORT, add_link_args


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 1280x720, got {text!r}") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"size too small: {text}")
    return w, h


def character_from_args(args: argparse.Namespace):
    """The glTF character of --character/--bone-map, or None for the procedural mannequin."""
    if not args.character:
        return None
    path = resources.character_path(args.character)
    bone_map = args.bone_map or resources.bone_map_beside(path)
    if not bone_map:
        raise ValueError(
            f'{path}: --character needs --bone-map (TOML [joints] table of canonical = "bone name", or JSON '
            f'{{"joints": {{...}}}}), or a map beside it named {path.stem}.toml'
        )
    from fightdemo.render.gltf import load_bone_map, load_character

    return load_character(path, load_bone_map(bone_map))


def add_character_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--character",
        help="your own skinned glTF/GLB character instead of the procedural mannequin: a file, or a NAME from "
        "~/.config/fightdemo/characters/ (NAME.glb with NAME.toml beside it); see docs/characters.md",
    )
    p.add_argument(
        "--bone-map",
        help='bone-name map for --character: TOML [joints] canonical = "bone" (as '
        "fightdemo/mocap/skeletons/*.toml) or JSON (default: the .toml/.json beside the character)",
    )


def _cmd_record(args: argparse.Namespace) -> int:
    import json

    from fightdemo.app.overlays import Overlays
    from fightdemo.app.record import record
    from fightdemo.game.models import load_models
    from fightdemo.game.rules import load_rules

    character = character_from_args(args)  # a bad file fails before the models load
    overlays = Overlays.from_names(args.debug.split(",") if args.debug else [])
    rules = None if args.no_rules else load_rules(args.rules)
    models = load_models(args.models, layers=args.layers)
    summary = record(
        resources.script_path(args.script),
        args.out,
        models,
        frames=args.frames,
        size=args.size,
        fps=args.fps,
        overlays=overlays,
        seed=args.seed,  # None: the script's seed (a replay's), else 0
        progress=not args.quiet,
        character=character,
        rules=rules,
        hud=not args.no_hud,
        slowmo=not args.no_slowmo,
        ai_levels=tuple(v.strip() for v in args.difficulty.split(",")) if args.difficulty else (),
    )
    if args.gif:
        from fightdemo.app.writers import make_gif

        make_gif(
            args.out,
            args.gif,
            start=args.gif_start,
            seconds=args.gif_seconds,
            width=args.gif_width,
            fps=args.gif_fps,
            colors=args.gif_colors,
            speed=args.gif_speed,
        )
        summary["gif"] = args.gif
    print(json.dumps(summary, indent=1))
    return 0 if summary["finite"] else 1


def _cmd_play(args: argparse.Namespace) -> int:
    from fightdemo.app.overlays import Overlays
    from fightdemo.app.play import play
    from fightdemo.game.ai import ai_level
    from fightdemo.game.rules import load_rules

    keep("layer masks as last saved from the panel (a game keeps nothing else)")
    ai_level(args.difficulty)
    netplay = None
    if args.host is not None or args.join:
        from fightdemo.app.netplay import NetplayOptions
        from fightdemo.net.link import Emulation

        if args.script or args.no_rules:
            raise ValueError("--host / --join play a match with live input: leave out --script and --no-rules")
        emulation = Emulation(args.rtt_ms, args.jitter_ms, args.loss, args.reorder, args.link_seed)
        netplay = NetplayOptions(args.host, args.join, args.input_delay, args.prediction, emulation)
    return play(
        models_dir=args.models,
        layers=args.layers,
        size=args.size,
        script=resources.script_path(args.script) if args.script else None,
        fullscreen=args.fullscreen,
        vsync=not args.no_vsync,
        frames=args.frames,
        screenshot=args.screenshot,
        character=character_from_args(args),
        overlays=Overlays.from_names(args.debug.split(",") if args.debug else []),
        players=args.players,
        designer=args.designer,
        rules=None if args.no_rules else load_rules(args.rules),
        difficulty=args.difficulty,
        skip_title=args.skip_title,
        save_replay=args.save_replay,
        overlap_steps=args.overlap_steps,
        netplay=netplay,
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``play`` and ``record`` to the ``fightdemo`` command line."""
    play = sub.add_parser(
        "play",
        help="open the game window: a best-of-three match, keyboard and gamepads, player HUD, designer panel",
        description="The game in a glfw window (OpenGL 3.3): title screen (players, CPU difficulty), a best-of-three "
        "match (assets/rules.toml) with the player HUD and the fighting-game camera, pause menu (Esc / Start), "
        "results (rematch, title, quit); fixed 30 Hz simulation, display-rate interpolation, keyboard for two "
        "players and any gamepads. For designers: F1 the designer panel (layer masks, gains, blend times; save/reload "
        "assets/layers.toml), F2 the timing HUD (both closed unless --designer), F3 freeze, F4 step, F5 camera back "
        "to the fight; mouse orbit/zoom while the panel is open. Menus: arrows or W/S, Enter/Space (A) to choose.",
    )
    play.add_argument(
        "--models",
        default=None,
        help="models folder (default: ~/.config/fightdemo/models/ if it holds a whole set, else the shipped models)",
    )
    play.add_argument(
        "--layers",
        default=None,
        help="layer mask config to edit (default: ~/.config/fightdemo/layers.toml if present, else the shipped one)",
    )
    play.add_argument("--size", type=_size, default=(1280, 720), help="window size WIDTHxHEIGHT (default 1280x720)")
    play.add_argument(
        "--script", help="drive the fighters from an input script (a TOML file or a shipped name: showcase)"
    )
    play.add_argument(
        "--players",
        type=int,
        choices=(0, 1, 2),
        default=1,
        help="human players (default 1: fighter 2 is the opponent AI until a second gamepad is plugged in; 0: "
        "AI vs AI)",
    )
    play.add_argument("--fullscreen", action="store_true", help="fullscreen on the primary monitor")
    play.add_argument("--no-vsync", action="store_true", help="render as fast as possible (shows the renderer's fps)")
    play.add_argument(
        "--debug",
        help="overlays switched on at start: series, contacts, colliders, hits, redirected, gating, or all "
        "(the panel toggles them)",
    )
    play.add_argument(
        "--frames",
        type=int,
        help="quit after this many display frames and report the fps over them (after the first 10) and where a "
        "frame's time goes (smoke tests, screenshots, speed: --frames 600 --no-vsync --skip-title)",
    )
    play.add_argument(
        "--overlap-steps",
        action="store_true",
        help="run each frame's simulation steps in a worker thread while the frame is swapped onto the screen (a "
        "frame more latency; on the shared 2-core host no clear fps gain was measured; not while the panel is open)",
    )
    play.add_argument("--designer", action="store_true", help="start with the designer panel and the timing HUD open")
    play.add_argument("--skip-title", action="store_true", help="straight into the fight, no title screen")
    play.add_argument(
        "--difficulty", default="normal", help="the CPU opponent's difficulty, easy|normal|hard (default normal)"
    )
    play.add_argument("--rules", default=None, help="match rules (default: assets/rules.toml)")
    play.add_argument("--no-rules", action="store_true", help="no match, no player HUD: the endless fight")
    play.add_argument(
        "--save-replay",
        metavar="FILE",
        help="at exit, write the last match's commands of both fighters as an input script (replay it with "
        "fightdemo run --script FILE or fightdemo record --script FILE)",
    )
    play.add_argument(
        "--screenshot", help="with --frames: save the last frame of the window (panel and HUD included) as PNG"
    )
    net = play.add_argument_group("online play (rollback netplay over UDP; docs/netplay.md)")
    net.add_argument(
        "--host",
        nargs="?",
        type=int,
        const=DEFAULT_PORT,
        metavar="PORT",
        help=f"wait for a player to join on this UDP port (default {DEFAULT_PORT}); you play fighter 1",
    )
    net.add_argument("--join", metavar="HOST[:PORT]", help="join a host; you play fighter 2")
    net.add_argument("--input-delay", type=int, default=1, help="frames of input delay (default 1; the host's counts)")
    net.add_argument(
        "--prediction", type=int, default=4, help="frames the other's input may be predicted (default 4; the host's)"
    )
    add_link_args(play)
    add_character_args(play)
    play.set_defaults(func=_cmd_play)

    rec = sub.add_parser(
        "record",
        help="render an input script offscreen (EGL) to MP4 or PNG frames",
        description="Simulate an input script with the game's 30 Hz step and render every frame offscreen "
        "(EGL, no display needed) to an MP4 (imageio-ffmpeg) or, when --out has no video suffix, "
        "to numbered PNG frames in that folder. Two fighters play the match (assets/rules.toml) with the player HUD "
        "and the fighting-game camera; a replay written by 'fightdemo run' or 'play --save-replay' records the same "
        "match bit for bit (the summary's motion_sha256 equals the run's).",
    )
    rec.add_argument(
        "--script", required=True, help="input script: a TOML file, or a shipped script by name (showcase, walk_punch)"
    )
    rec.add_argument("--out", required=True, help="fight.mp4 (or .mkv/.mov/.webm) or a folder for PNG frames")
    rec.add_argument("--frames", type=int, help="30 Hz steps to simulate (default: the script's length)")
    rec.add_argument("--size", type=_size, default=(960, 540), help="image size WIDTHxHEIGHT (default 960x540)")
    rec.add_argument(
        "--fps",
        type=int,
        default=30,
        help="output frame rate, a multiple of 30; above 30 interpolates between steps (default 30)",
    )
    rec.add_argument(
        "--debug", help="comma-separated overlays: series, contacts, colliders, hits, redirected, gating, or all"
    )
    rec.add_argument("--gif", help="also write a GIF made from the video (for the README)")
    rec.add_argument("--gif-start", type=float, default=0.0, help="GIF start time in seconds (default 0)")
    rec.add_argument("--gif-seconds", type=float, default=None, help="GIF length in seconds (default: all)")
    rec.add_argument("--gif-width", type=int, default=400, help="GIF width in pixels (default 400)")
    rec.add_argument("--gif-fps", type=float, default=10, help="GIF frame rate (default 10)")
    rec.add_argument("--gif-colors", type=int, default=48, help="GIF palette size (default 48)")
    rec.add_argument("--gif-speed", type=float, default=1.0, help="GIF playback speed, e.g. 2.5 (default 1)")
    rec.add_argument(
        "--models",
        default=None,
        help="models folder (default: ~/.config/fightdemo/models/ if it holds a whole set, else the shipped models)",
    )
    rec.add_argument(
        "--layers",
        default=None,
        help="layer mask config (default: ~/.config/fightdemo/layers.toml if present, else the shipped one)",
    )
    rec.add_argument(
        "--seed", type=int, default=None, help="seed of the fighters' random choices (default: the script's, else 0)"
    )
    rec.add_argument("--quiet", action="store_true", help="no progress line")
    rec.add_argument(
        "--rules",
        default=None,
        help="match rules (default: assets/rules.toml); the recording ends a second after the match",
    )
    rec.add_argument("--no-rules", action="store_true", help="no match (no health, rounds, HUD): the plain fight")
    rec.add_argument(
        "--difficulty", help="opponent AI difficulty per fighter, easy|normal|hard, comma-separated (as for run)"
    )
    rec.add_argument("--no-hud", action="store_true", help="the match without the player HUD drawn on it")
    rec.add_argument(
        "--no-slowmo", action="store_true", help="no KO slow-down (one image per step at --fps 30, as the step runs)"
    )
    add_character_args(rec)
    rec.set_defaults(func=_cmd_record)
