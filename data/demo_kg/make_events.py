#!/usr/bin/env python3
"""Generate the demo YE-KG event records: indoor house tours in the STE-VLN paper's style.

Each tour (a "video") is a random walk over a plausible house layout, starting at the entrance. Walking from one
room to the next gives an **Event** node, "[source room] -> [action] -> [target room]", described in natural
language with what is seen on arrival; pausing in a room gives a **Scene** node with static details only (the paper's
"The room has red curtains and a wooden table ..."). About two events per scene, as in the paper.

Output: JSONL, one record per node, ordered by (video_id, order):
  {"video_id": "tour_007", "order": 3, "label": "Event"|"Scene", "description": "...",
   "source_room": "hallway", "action": "walk along the hallway", "target_room": "bathroom"}
For a Scene, source_room == target_room (the room described) and action is "look around".

Descriptions are templated but varied (several phrasings, random objects and attributes per room) and seeded, so
the file is reproducible:  python3 data/demo_kg/make_events.py > data/demo_kg/events.jsonl
Kitchen descriptions never mention a sink, so "find the sink" means the bathroom. Event descriptions name
objects of the target room only (the source room by name), so an event is "about" where it leads.
Standard library only.
"""

from __future__ import annotations

import argparse
import json
import random
import sys

SEED = 20240607
N_TOURS = 52

# Which rooms a doorway / passage can connect in these houses, with the typical action for the move.
ADJ: dict[str, list[str]] = {
    "entrance": ["hallway", "living room", "staircase", "garage"],
    "hallway": ["living room", "kitchen", "bathroom", "bedroom", "study", "laundry room", "staircase", "entrance",
                "dining room"],
    "living room": ["kitchen", "dining room", "balcony", "hallway", "staircase", "study"],
    "kitchen": ["dining room", "living room", "laundry room", "hallway"],
    "dining room": ["kitchen", "living room", "balcony", "hallway"],
    "bedroom": ["bathroom", "hallway", "balcony"],
    "bathroom": ["bedroom", "hallway"],
    "study": ["hallway", "living room"],
    "laundry room": ["kitchen", "hallway", "garage"],
    "balcony": ["living room", "bedroom", "dining room"],
    "garage": ["laundry room", "entrance"],
    "staircase": ["hallway", "living room", "entrance", "bedroom"],
}

# Objects and static details seen in each room (noun phrases; none of the kitchen ones is a sink).
DETAILS: dict[str, list[str]] = {
    "living room": [
        "a grey sectional sofa with patterned cushions", "a large flat-screen TV mounted above a low media console",
        "a glass coffee table on a thick wool rug", "a leather armchair next to a floor lamp",
        "a tall bookshelf full of novels and board games", "a brick fireplace with candles on the mantel",
        "the TV remote lying on the sofa armrest", "floor-to-ceiling windows with sheer curtains",
        "a home-cinema sound bar under a big television screen", "a projector screen facing a deep sofa for film nights",
        "a corner sofa facing a wall-mounted television", "a pair of velvet armchairs around a side table",
    ],
    "kitchen": [
        "a tall stainless-steel fridge", "an electric kettle on the counter", "a row of water bottles beside the fridge",
        "a water dispenser with a stack of glasses", "a gas stove under a chrome range hood",
        "white cupboards and a marble countertop", "a kitchen island with three bar stools",
        "a microwave built in above the oven", "a coffee machine next to a jar of biscuits",
        "a filter jug of drinking water on the worktop", "a fruit basket and a toaster on the counter",
        "a pantry stocked with snacks, cereal and bread", "a pot of soup simmering on the stove",
        "a spice rack and a knife block beside the chopping board",
    ],
    "bathroom": [
        "a white porcelain sink under a round mirror", "fresh towels folded on a heated rail",
        "a glass-walled walk-in shower", "a freestanding bathtub by a frosted window",
        "toothbrushes in a cup beside the sink", "a toilet next to a small frosted window",
        "a double vanity with two sinks and a long mirror", "a mirrored medicine cabinet above the washbasin",
        "a soap dispenser and hand towels by the sink", "grey tiles and a rainfall shower head",
        "a washbasin with a chrome tap and a toilet beside it", "a sink set into a vanity cabinet under a lit mirror",
    ],
    "bedroom": [
        "a double bed with white linen and several pillows", "a tall wooden wardrobe with mirrored doors",
        "nightstands with bedside lamps on both sides of the bed", "a soft duvet and a knitted throw on the bed",
        "blackout curtains over a wide window", "a chest of drawers with a jewellery box on top",
        "a single bed under a slanted ceiling", "a reading lamp and an alarm clock on the nightstand",
        "a built-in closet and a full-length mirror", "a queen-size bed facing a small dressing table",
        "a wardrobe of folded jumpers and cardigans", "a comfortable bed with fluffy pillows in a quiet, dim room",
    ],
    "bedroom": [
        "a double bed with white linen and several pillows", "a tall wooden wardrobe with mirrored doors beside the bed",
        "nightstands with bedside lamps on both sides of the bed", "a soft duvet and a knitted throw on the bed",
        "blackout curtains for sleeping late and a wide bed", "a chest of drawers at the foot of the bed",
        "a single bed under a slanted ceiling", "a reading lamp and an alarm clock on the nightstand by the bed",
        "a built-in closet across from a neatly made bed", "a queen-size bed facing a small dressing table",
        "a wardrobe of folded jumpers and cardigans next to the bed",
        "a comfortable bed with fluffy pillows in a quiet, dim room",
    ],
    "hallway": [
        "a coat rack with jackets and scarves", "a long runner rug on a polished wooden floor",
        "framed family photos along the wall", "several closed white doors on both sides",
        "a narrow console table with a bowl for keys", "recessed ceiling lights and a light switch panel",
        "a shoe cabinet under a wall mirror", "a smoke detector and a thermostat on the wall",
    ],
    "dining room": [
        "a long oak dining table with six chairs", "a crystal chandelier above the table",
        "a sideboard holding plates and wine glasses", "place mats and candles on the table",
        "a round table set for four with napkins", "a glass cabinet of porcelain dishes",
        "upholstered chairs around an extendable table", "a vase of flowers at the centre of the table",
        "a table laid with dinner plates and cutlery for a family meal", "a long bench seat at a table set for supper",
        "chairs pulled up to the table where the family has its meals",
    ],
    "study": [
        "a wooden desk with a computer monitor and keyboard", "an ergonomic office chair",
        "a printer on a filing cabinet", "bookshelves of binders and reference books",
        "a desk lamp beside a stack of papers", "a laptop docked next to two screens",
        "a whiteboard covered in notes", "a leather swivel chair in front of a writing desk",
    ],
    "laundry room": [
        "a front-loading washing machine", "a tumble dryer stacked on the washer",
        "a wicker laundry basket full of clothes", "an ironing board folded against the wall",
        "bottles of detergent and fabric softener on a shelf", "a clothes drying rack with shirts on hangers",
        "a utility tub and a mop bucket", "a washer and dryer side by side under a countertop",
        "an iron resting on an ironing board next to a pile of shirts",
    ],
    "balcony": [
        "potted plants and hanging flower baskets", "two outdoor chairs and a small bistro table",
        "a glass railing with a view over the street", "a clothesline stretched between two posts",
        "a wooden deck floor and a folded parasol", "a barbecue grill in the corner",
        "a hammock and string lights", "planters with herbs along the railing",
        "an open-air deck in the sunshine and breeze", "outdoor seating under the open sky",
    ],
    "garage": [
        "a parked car and oil stains on the concrete floor", "a workbench with hand tools on a pegboard",
        "two bicycles hanging on wall hooks", "metal storage shelves of cardboard boxes",
        "a lawn mower and garden tools", "a roll-up door and a freezer chest",
        "winter tyres stacked by the wall", "a toolbox and an extension ladder",
    ],
    "staircase": [
        "a wooden banister curving up to the landing", "carpeted steps with brass rods",
        "a window on the half-landing", "a spiral staircase with metal railings",
        "a stair runner and paintings along the wall", "a steep flight of stairs to the upper floor",
    ],
    "entrance": [
        "the front door with a doormat", "an umbrella stand and a shoe rack",
        "a low seat for putting on boots", "a peephole and an intercom by the door",
        "a wall hook with keys and a mirror", "a small foyer with a tiled floor",
        "a porch light and a video intercom beside the front door", "a welcome mat inside the main door for visitors",
        "the front door where visitors are greeted when they arrive",
    ],
}

ROOM_ALIASES: dict[str, list[str]] = {
    "living room": ["living room", "lounge", "sitting room"],
    "kitchen": ["kitchen", "open kitchen"],
    "bathroom": ["bathroom", "washroom"],
    "bedroom": ["bedroom", "master bedroom", "spare bedroom"],
    "hallway": ["hallway", "corridor"],
    "dining room": ["dining room", "dining area"],
    "study": ["study", "home office"],
    "laundry room": ["laundry room", "utility room"],
    "balcony": ["balcony", "terrace"],
    "garage": ["garage"],
    "staircase": ["stairwell", "stair hall"],
    "entrance": ["entrance", "entryway", "front hall"],
}


# Preference for where a tour goes next (the hallway is a passage, not a destination).
WEIGHT = {"hallway": 0.5, "staircase": 0.6, "entrance": 1.5, "bathroom": 2.0, "bedroom": 1.6, "kitchen": 1.4,
          "laundry room": 1.2, "study": 1.2, "garage": 1.2}


def action_for(rng: random.Random, src: str, tgt: str) -> str:
    if tgt == "staircase":
        return rng.choice(["walk to the foot of the stairs", "approach the stairs"])
    if src == "staircase":
        return rng.choice(["step off the landing", "walk on from the landing", "turn away from the banister"])
    if tgt == "balcony":
        return rng.choice(["step through the sliding glass door", "open the glass door"])
    if src == "balcony":
        return rng.choice(["step back inside through the glass door", "come in from outside"])
    if "hallway" in (src, tgt):
        return rng.choice(["walk along the hallway", "walk across the corridor", "turn into a doorway",
                           "go through a door", "turn left through an open door", "turn right at the end"])
    return rng.choice(["walk through the doorway", "pass through an archway", "go through a door",
                       "walk straight ahead", "turn left", "turn right", "walk past the door frame"])


def event_text(rng: random.Random, src: str, action: str, tgt: str) -> str:
    s = rng.choice(ROOM_ALIASES[src])
    t = rng.choice(ROOM_ALIASES[tgt])
    d1, d2 = rng.sample(DETAILS[tgt], 2)
    templates = [
        f"The camera leaves the {s}, {action_ing(action)}, and enters the {t}, where there is {d1}.",
        f"From the {s}, {action} and arrive in the {t} with {d1} and {d2}.",
        f"Exit the {s}, {action}, and step into the {t}; {d1} comes into view.",
        f"Walking out of the {s}, the tour goes on to {action} and reaches the {t}, showing {d1}.",
        f"Leave the {s} and {action} to get into the {t}, which has {d1}.",
        f"After the {s}, the viewer continues: {action} into the {t}, passing {d1} and {d2}.",
        f"Moving from the {s}, {action} and stop inside the {t} beside {d1}.",
    ]
    return rng.choice(templates)


def action_ing(action: str) -> str:
    verb, _, rest = action.partition(" ")
    ing = {"walk": "walking", "go": "going", "turn": "turning", "pass": "passing", "step": "stepping",
           "open": "opening", "climb": "climbing", "approach": "approaching", "come": "coming"}.get(verb, verb + "ing")
    return f"{ing} {rest}".strip()


def scene_text(rng: random.Random, room: str) -> str:
    r = rng.choice(ROOM_ALIASES[room])
    d1, d2, d3 = rng.sample(DETAILS[room], 3)
    light = rng.choice(["warmly lit", "small but tidy", "spacious", "cosy", "modern"])
    templates = [
        f"The {r} has {d1} and {d2}.",
        f"A {light} {r} with {d1}, {d2} and {d3}.",
        f"Inside the {r}: {d1}, next to {d2}.",
        f"The camera pans around the {r}, showing {d1} and {d2}.",
        f"This {r} is {light}, with {d1}.",
    ]
    return rng.choice(templates)


def tour(rng: random.Random, video_id: str) -> list[dict]:
    length = rng.randint(6, 10)  # rooms visited
    room = rng.choice(["entrance"] * 3 + ["hallway", "living room"])
    prev = None
    records: list[dict] = []

    def add(label: str, desc: str, src: str, action: str, tgt: str) -> None:
        records.append({"video_id": video_id, "order": len(records), "label": label, "description": desc,
                        "source_room": src, "action": action, "target_room": tgt})

    for step in range(length):
        if rng.random() < 0.45 and room not in ("staircase",):
            add("Scene", scene_text(rng, room), room, "look around", room)
        if step == length - 1:
            break
        options = [r for r in ADJ[room] if r != prev] or ADJ[room]
        nxt = rng.choices(options, weights=[WEIGHT.get(r, 1.0) for r in options])[0]
        act = action_for(rng, room, nxt)
        add("Event", event_text(rng, room, act, nxt), room, act, nxt)
        prev, room = room, nxt
    return records


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--tours", type=int, default=N_TOURS)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    seen: set[str] = set()
    n = 0
    for i in range(args.tours):
        for rec in tour(rng, f"tour_{i:03d}"):
            # Keep descriptions unique: rephrase duplicates once, then append the tour id if still equal.
            if rec["description"] in seen:
                rec["description"] = rec["description"].rstrip(".") + f", in tour {i}."
            seen.add(rec["description"])
            sys.stdout.write(json.dumps(rec, ensure_ascii=False) + "\n")
            n += 1
    print(f"{n} records in {args.tours} tours", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
