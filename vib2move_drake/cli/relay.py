"""``vib2move relay``: the vibration relay program (runs on the Raspberry Pi).

Its settings come from the station's own scenario file (``--scenario``,
default the bundled ``hardware``, as ``vib2move run --scenario hardware``):
the LCM URL and the vibration channels of ``station.interface`` and its
``relay`` section, read without Drake (devices.config.load_relay_settings),
so the relay and the station agree by construction.  An option given on
the command line overrides the file's value (and is logged as such).
"""

from __future__ import annotations

from vib2move_drake.cli import CliError
from vib2move_drake.cli.parsing import finite_float

HELP = ("Drive the vibration relay from the station's heartbeat (Raspberry "
        "Pi; needs the lcm, gpiozero and pyyaml packages).")

#: Option -> (RelaySettings field or RelayConfig field under "relay.").
OVERRIDES = {"lcm_url": "lcm_url", "command_channel": "command_channel",
             "status_channel": "status_channel", "pin": "relay.gpio_pin",
             "active_high": "relay.active_high",
             "timeout": "relay.heartbeat_timeout",
             "max_on": "relay.max_on_time",
             "status_period": "relay.status_period"}


def add_arguments(parser):
    from vib2move_drake.devices.console import LEVELS

    parser.add_argument(
        "--scenario", metavar="NAME|FILE.yaml", default="hardware",
        help="the station's scenario file, whose station.interface gives "
             "the LCM URL, the channels and the relay section (default "
             "%(default)s: the bundled systems/hardware.yaml)")
    parser.add_argument("--lcm-url", metavar="URL", default=None,
                        help="LCM bus of the station (default: the "
                             "scenario's station.interface.lcm_url)")
    parser.add_argument("--status-url", metavar="URL",
                        help="where to publish the status (default: the "
                             "same bus), e.g. file://relay.lcmlog?mode=w")
    parser.add_argument("--command-channel", default=None,
                        help="default: the scenario's "
                             "vibration_command_channel")
    parser.add_argument("--status-channel", default=None,
                        help="default: the scenario's "
                             "vibration_status_channel")
    parser.add_argument("--pin", type=int, default=None,
                        help="BCM GPIO number of the relay input (default: "
                             "the scenario's relay.gpio_pin)")
    polarity = parser.add_mutually_exclusive_group()
    polarity.add_argument("--active-high", dest="active_high",
                          action="store_true", default=None,
                          help="pin high = relay on (default: the "
                               "scenario's relay.active_high)")
    polarity.add_argument("--active-low", dest="active_high",
                          action="store_false",
                          help="pin low = relay on (low-level-trigger "
                               "boards)")
    parser.add_argument("--timeout", type=finite_float, default=None,
                        metavar="S",
                        help="seconds without a fresh command before the "
                             "relay goes off (default: the scenario's "
                             "relay.heartbeat_timeout)")
    parser.add_argument("--max-on", type=finite_float, default=None,
                        metavar="S",
                        help="longest continuous on-time, seconds; then off "
                             "until an off command (default: the "
                             "scenario's relay.max_on_time)")
    parser.add_argument("--status-period", type=finite_float, default=None,
                        metavar="S",
                        help="seconds between status messages (default: the "
                             "scenario's relay.status_period)")
    parser.add_argument("--duration", type=finite_float, metavar="S",
                        help="stop after this many seconds (default: run "
                             "until SIGINT/SIGTERM)")
    parser.add_argument("--log-level", choices=LEVELS, default="info",
                        help="the log's least level (default %(default)s); "
                             "lines go to stderr with their time")


def settings_of(args):
    """The RelaySettings of ``args``: the scenario's, with the options
    given on the command line on top.  Returns (settings, overridden: the
    scenario fields the command line changed to another value)."""
    import dataclasses

    from vib2move_drake.devices.config import load_relay_settings

    settings = load_relay_settings(args.scenario)
    relay, top, overridden = {}, {}, []
    for option, field in OVERRIDES.items():
        value = getattr(args, option)
        if value is None:
            continue
        if field.startswith("relay."):
            name = field[len("relay."):]
            current = getattr(settings.relay, name)
            relay[name] = value
        else:
            current = getattr(settings, field)
            top[field] = value
        if value != current:
            overridden.append(field)
    settings = dataclasses.replace(
        settings, relay=dataclasses.replace(settings.relay, **relay), **top)
    settings.relay.validate()
    if "://" not in settings.lcm_url:
        raise ValueError(f"--lcm-url {settings.lcm_url!r} is not an LCM URL")
    return settings, overridden


def run(args) -> int:
    from vib2move_drake.devices.console import configure_logging
    from vib2move_drake.devices.relay import LOG, Relay

    configure_logging(args.log_level)
    settings, overridden = settings_of(args)
    config = settings.relay
    # gpiozero is optional (the hardware extra): imported on use.
    from gpiozero.exc import BadPinFactory

    try:
        relay = Relay(config, settings.lcm_url, settings.command_channel,
                      settings.status_channel, status_url=args.status_url)
    except BadPinFactory:
        raise CliError(
            "gpiozero finds no GPIO here: on a Raspberry Pi install lgpio "
            "(apt install python3-lgpio); to try it elsewhere set "
            "GPIOZERO_PIN_FACTORY=mock") from None
    polarity = "active-high" if config.active_high else "active-low"
    LOG.info("GPIO %d (%s), commands on %s, status on %s, LCM %s, "
             "timeout %g s, max on %g s, status every %g s", config.gpio_pin,
             polarity, settings.command_channel, settings.status_channel,
             settings.lcm_url, config.heartbeat_timeout, config.max_on_time,
             config.status_period)
    LOG.info("settings from %s (station.interface)", settings.source)
    if overridden:
        LOG.warning("the command line changed %s from the scenario's; the "
                    "station does not see that (put it in the scenario file "
                    "instead)", ", ".join(overridden))
    return relay.run(duration=args.duration)
