// Rabbit Ear folding a FOLD file's crease pattern: median time, run by bench/run_all.py.
//
//     node bench/rabbit_ear_fold.js FILE.fold [RUNS]
//
// Needs the npm package rabbit-ear where node finds it from bench/ (e.g. `cd bench && npm install
// --no-save rabbit-ear`, or NODE_PATH). Reads the file's crease-pattern frame (the frame marked
// "creasePattern", else the first flat one; frame_inherit resolved), builds the face adjacency
// once (topology, as our folded_state caches its sheet's), warms up 3 calls, then times RUNS calls of
// ear.graph.makeVerticesCoordsFolded (face matrices along a spanning tree, then every vertex moved:
// the 3-D folded form from edges_foldAngle). Prints one JSON line: median and min seconds, the
// cold time (topology included), faces, vertices, edges, the frame used and Rabbit Ear's version.

"use strict";
const fs = require("fs");
const path = require("path");

function load() {
	for (const name of ["rabbit-ear", "ear"]) {
		try {
			const ear = require(name);
			let version = "?";
			for (let dir = path.dirname(require.resolve(name)); dir !== path.dirname(dir); dir = path.dirname(dir)) {
				const pkg = path.join(dir, "package.json");
				if (fs.existsSync(pkg)) {
					version = JSON.parse(fs.readFileSync(pkg, "utf8")).version || "?";
					break;
				}
			}
			return { ear, name, version, where: path.dirname(require.resolve(name)) };
		} catch (e) { /* try the next name */ }
	}
	return null;
}

function frames(doc) {
	const top = {};
	for (const [k, v] of Object.entries(doc)) {
		if (!k.startsWith("file_")) { top[k] = v; }
	}
	const out = [top];
	for (const f of doc.file_frames || []) {
		const parent = f.frame_inherit ? out[f.frame_parent || 0] : {};
		out.push({ ...parent, ...f });
	}
	return out;
}

function isFlat(frame) {
	return (frame.vertices_coords || []).every(c => c.length < 3 || Math.abs(c[2]) < 1e-9);
}

function creasePattern(doc) {
	const fs_ = frames(doc);
	const marked = fs_.findIndex(f => (f.frame_classes || []).includes("creasePattern") && f.faces_vertices);
	if (marked >= 0) { return [marked, fs_[marked]]; }
	const flat = fs_.findIndex(f => f.faces_vertices && f.edges_vertices && isFlat(f));
	if (flat >= 0) { return [flat, fs_[flat]]; }
	throw new Error("no crease-pattern frame (flat, with faces) in this file");
}

function median(xs) {
	const s = [...xs].sort((a, b) => a - b);
	const m = s.length >> 1;
	return s.length % 2 ? s[m] : (s[m - 1] + s[m]) / 2;
}

function main() {
	const [file, runsArg] = process.argv.slice(2);
	if (!file) {
		console.error("usage: node bench/rabbit_ear_fold.js FILE.fold [RUNS]");
		process.exit(2);
	}
	const lib = load();
	if (!lib) {
		console.log(JSON.stringify({ error: "rabbit-ear is not installed (npm install rabbit-ear)" }));
		process.exit(3);
	}
	const { ear } = lib;
	const runs = Math.max(1, parseInt(runsArg || "15", 10));
	const [index, frame] = creasePattern(JSON.parse(fs.readFileSync(file, "utf8")));
	const base = {
		vertices_coords: frame.vertices_coords,
		edges_vertices: frame.edges_vertices,
		edges_assignment: frame.edges_assignment,
		edges_foldAngle: frame.edges_foldAngle,
		faces_vertices: frame.faces_vertices,
	};
	const topology = g => ({
		...g,
		faces_faces: ear.graph.makeFacesFaces(g),
		vertices_faces: ear.graph.makeVerticesFaces(g),
	});
	let t = process.hrtime.bigint();
	const graph = topology(base);
	const topo = Number(process.hrtime.bigint() - t) / 1e9;
	const folded = ear.graph.makeVerticesCoordsFolded(graph, 0);
	const cold = Number(process.hrtime.bigint() - t) / 1e9;
	for (let i = 0; i < 3; i += 1) { ear.graph.makeVerticesCoordsFolded(graph, 0); } // JIT warm-up
	const times = [];
	for (let i = 0; i < runs; i += 1) {
		t = process.hrtime.bigint();
		ear.graph.makeVerticesCoordsFolded(graph, 0);
		times.push(Number(process.hrtime.bigint() - t) / 1e9);
	}
	const moved = folded.filter(c => c.some(x => !Number.isFinite(x))).length;
	console.log(JSON.stringify({
		file: path.basename(file),
		frame: index,
		faces: base.faces_vertices.length,
		vertices: base.vertices_coords.length,
		edges: base.edges_vertices.length,
		runs,
		median_s: median(times),
		min_s: Math.min(...times),
		cold_s: cold,
		topology_s: topo,
		non_finite_vertices: moved,
		module: lib.name,
		where: lib.where,
		version: lib.version,
		node: process.version,
	}));
}

main();
