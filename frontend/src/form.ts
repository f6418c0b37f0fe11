// The submit form, built from GET /api/presets and the field metadata of the OpenAPI document
// (src/generated/fields.json). The server is the validator: the form sends what was typed and
// shows each 422 problem next to the input its `loc` names.
import { api, ApiError, reportAuthRefusal, type Experiment, type ExperimentCreate, type Preset } from './api';
import { controllerColor } from './colors';
import { h, clear } from './dom';
import { mapProblems } from './errors';
import fieldsJson from './generated/fields.json';
import { LAB } from './paper';
import { getToken } from './token';

interface FieldMeta {
  type?: string;
  title?: string;
  description?: string;
  minimum?: number;
  maximum?: number;
  exclusiveMinimum?: number;
  exclusiveMaximum?: number;
  enum?: string[];
  nullable?: boolean;
}
const FIELDS = fieldsJson as unknown as Record<string, FieldMeta> & { $protocol: Record<'trials' | 'steps' | 'period', number> };
/** The paper's protocol (100 trials × 3,000,000 steps, periods of 50,000): ExperimentSpec's
 * defaults in the server's OpenAPI document. */
export const PAPER_PROTOCOL = FIELDS.$protocol;

type Json = null | boolean | number | string | Json[] | { [k: string]: Json };

interface Field {
  key: string;
  wrap: HTMLElement;
  input?: HTMLElement;
  error: HTMLElement;
}

export function deepEqual(a: unknown, b: unknown): boolean {
  if (a === b) return true;
  if (typeof a !== typeof b || a === null || b === null || typeof a !== 'object') return false;
  if (Array.isArray(a) !== Array.isArray(b)) return false;
  const ka = Object.keys(a as object);
  const kb = Object.keys(b as object);
  if (ka.length !== kb.length) return false;
  return ka.every((k) => deepEqual((a as Record<string, unknown>)[k], (b as Record<string, unknown>)[k]));
}

/** A field's bounds from its schema, e.g. "> 0, ≤ 100"; '' without any. */
export function bounds(meta: FieldMeta | undefined): string {
  if (!meta) return '';
  const out: string[] = [];
  if (meta.minimum !== undefined) out.push(`≥ ${meta.minimum.toLocaleString('en-US')}`);
  if (meta.exclusiveMinimum !== undefined) out.push(`> ${meta.exclusiveMinimum.toLocaleString('en-US')}`);
  if (meta.maximum !== undefined) out.push(`≤ ${meta.maximum.toLocaleString('en-US')}`);
  if (meta.exclusiveMaximum !== undefined) out.push(`< ${meta.exclusiveMaximum.toLocaleString('en-US')}`);
  return out.join(', ');
}

/** The help shown under a field: its description (the spec field's docstring, through the
 * OpenAPI document) and its bounds; null when the schema has neither. */
function fieldHelp(key: string): HTMLElement | null {
  const meta = FIELDS[key];
  const text = (meta?.description ?? '').replace(/\s+/g, ' ').trim();
  const range = bounds(meta);
  if (!text && !range) return null;
  return h('div', { class: 'field-help', id: `help-${key.replace(/\W/g, '-')}`, 'data-help-for': key },
    text ? h('span', { class: 'field-description' }, text) : null,
    range ? h('span', { class: 'field-bounds' }, `${text ? ' ' : ''}Range: ${range}.`) : null);
}

/** The top-level numbers: empty means "the server's default" (the paper's protocol). */
const NUMBERS: { key: keyof ExperimentCreate; label: string; placeholder: string }[] = [
  { key: 'trials', label: 'Trials', placeholder: 'server default' },
  { key: 'steps', label: 'Steps per trial', placeholder: 'server default' },
  { key: 'period', label: 'Period (steps)', placeholder: 'server default' },
  { key: 'seed', label: 'Seed', placeholder: '0' },
];

export interface SubmitFormOptions {
  onCreated: (e: Experiment) => void;
  initialPreset?: string;
}

const domId = (key: string) => key.replace(/\W/g, '-');

/** The form's fields by dotted key, each with its error slot, and the form-wide alert. */
class FieldErrors {
  readonly fields = new Map<string, Field>();
  readonly general = h('div', { class: 'form-general', role: 'alert', 'aria-live': 'polite' });

  register(key: string, wrap: HTMLElement, input?: HTMLElement): Field {
    const error = h('div', { class: 'field-error', 'data-error-for': key, id: `err-${domId(key)}` });
    wrap.append(error);
    wrap.dataset.field = key;
    if (input) input.setAttribute('aria-describedby', error.id);
    const f = { key, wrap, input, error };
    this.fields.set(key, f);
    return f;
  }

  /** A labelled input with its help (description and bounds) and error slot. */
  labelled(key: string, label: string, input: HTMLElement, extra?: HTMLElement | null): HTMLElement {
    const id = `f-${domId(key)}`;
    input.id = id;
    input.setAttribute('name', key);
    const help = fieldHelp(key);
    const wrap = h('div', { class: 'field' }, h('label', { for: id }, label), input, extra ?? null, help);
    this.register(key, wrap, input);
    if (help) input.setAttribute('aria-describedby', `${help.id} ${input.getAttribute('aria-describedby') ?? ''}`.trim());
    return wrap;
  }

  forget(prefix: string): void {
    for (const k of [...this.fields.keys()]) if (k.startsWith(prefix)) this.fields.delete(k);
  }

  clear(): void {
    for (const f of this.fields.values()) {
      f.error.textContent = '';
      f.wrap.classList.remove('invalid');
      f.input?.removeAttribute('aria-invalid');
    }
    this.general.replaceChildren();
  }

  /** Each message beside its field (`onField` is told of each key shown), the rest on top;
   * focuses the first field in error. */
  show(byField: Map<string, string[]>, generalMsgs: string[], onField: (key: string) => void): void {
    let first: Field | null = null;
    for (const [key, msgs] of byField) {
      const f = this.fields.get(key);
      if (!f) continue;
      f.error.textContent = msgs.join('; ');
      f.wrap.classList.add('invalid');
      f.input?.setAttribute('aria-invalid', 'true');
      onField(key);
      first ??= f;
    }
    if (generalMsgs.length) this.general.append(h('div', { class: 'alert error' }, generalMsgs.join('; ')));
    (first?.input ?? null)?.focus({ preventScroll: true });
    (first?.wrap ?? this.general).scrollIntoView({ block: 'nearest' });
  }
}

/** The input of one leaf of a controller spec: a select for an enum, a checkbox, a number, or
 * text (JSON text for lists and null). */
function leafInput(v: Json, meta: FieldMeta | undefined): HTMLInputElement | HTMLSelectElement {
  if (meta?.enum && typeof v === 'string') {
    const select = h('select', null, meta.enum.map((o) => h('option', { value: o }, o)));
    select.value = v;
    return select;
  }
  if (typeof v === 'boolean') return h('input', { type: 'checkbox', checked: v });
  if (typeof v === 'number') {
    return h('input', { type: 'number', step: 'any', value: v, min: meta?.minimum ?? null, max: meta?.maximum ?? null });
  }
  const input = h('input', { type: 'text', value: v === null || typeof v === 'string' ? (v ?? '') : JSON.stringify(v), 'data-json': typeof v !== 'string' ? 'true' : null });
  if (v === null) input.placeholder = 'null';
  return input;
}

interface Leaf {
  key: string;
  value: Json;
  input: HTMLInputElement | HTMLSelectElement;
}

/** What a leaf's input says; `bad` collects inputs that are not valid JSON. */
function leafValue({ key, value, input }: Leaf, bad: Map<string, string>): Json {
  if (input instanceof HTMLInputElement && input.type === 'checkbox') return input.checked;
  if (input instanceof HTMLInputElement && input.type === 'number') {
    const v = input.value === '' ? null : Number(input.value);
    return typeof v === 'number' && !Number.isFinite(v) ? input.value : v;
  }
  if (input.dataset.json) {
    const text = input.value.trim();
    try {
      return text === '' ? null : (JSON.parse(text) as Json);
    } catch {
      bad.set(key, 'not valid JSON (lists look like ["energy", "welfare"])');
      return value;
    }
  }
  return input.value;
}

/** The spec the leaves say, nested by their dotted keys (less the leading `controller`). */
function readLeaves(leaves: Leaf[], bad: Map<string, string>): Json {
  const out: Record<string, Json> = {};
  for (const leaf of leaves) {
    const v = leafValue(leaf, bad);
    const path = leaf.key.split('.').slice(1);
    let o = out;
    for (const p of path.slice(0, -1)) o = (o[p] ??= {}) as Record<string, Json>;
    o[path[path.length - 1]] = v;
  }
  return out;
}

/** The controller spec editor: one input per leaf of the spec, grouped by its first key, or the
 * spec as JSON text. */
class SpecEditor {
  readonly specBox = h('div', { class: 'spec-fields' });
  readonly jsonArea = h('textarea', { rows: 14, spellcheck: 'false', class: 'mono' });
  readonly modeFields = h('input', { type: 'radio', name: 'spec-mode', value: 'fields', checked: true });
  readonly modeJson = h('input', { type: 'radio', name: 'spec-mode', value: 'json' });
  readonly modified = h('span', { class: 'muted small' });
  readonly details: HTMLDetailsElement;
  private readonly jsonWrap = h('div', { class: 'field', hidden: true }, this.jsonArea);
  private leaves: Leaf[] = [];

  constructor(
    private readonly errors: FieldErrors,
    private readonly onChange: () => void,
  ) {
    this.details = h('details', { class: 'spec' },
      h('summary', null, 'Controller spec ', this.modified),
      h('div', { class: 'spec-mode' },
        h('label', null, this.modeFields, ' fields'), h('label', null, this.modeJson, ' JSON')),
      this.specBox);
    this.details.append(this.jsonWrap);
    errors.register('controller', this.details, this.jsonArea);
    this.modeFields.addEventListener('change', () => this.setMode(false));
    this.modeJson.addEventListener('change', () => this.setMode(true));
    this.jsonArea.addEventListener('input', onChange);
  }

  /** Inputs for every leaf of `spec` (and the JSON text). */
  load(spec: Json): void {
    this.buildFields(spec);
    this.jsonArea.value = JSON.stringify(spec, null, 2);
  }

  private buildFields(spec: Json): void {
    this.errors.forget('controller.');
    this.leaves = [];
    const groups = new Map<string, HTMLElement>();
    const groupOf = (name: string) => {
      let g = groups.get(name);
      if (!g) {
        g = h('fieldset', { class: 'spec-group' }, h('legend', null, name));
        groups.set(name, g);
      }
      return g;
    };
    const walk = (v: Json, path: string[]) => {
      if (v !== null && typeof v === 'object' && !Array.isArray(v)) {
        for (const [k, x] of Object.entries(v)) walk(x, [...path, k]);
        return;
      }
      const key = ['controller', ...path].join('.');
      const input = leafInput(v, FIELDS[key]);
      input.addEventListener('input', this.onChange);
      input.addEventListener('change', this.onChange);
      this.leaves.push({ key, value: v, input });
      const label = path.length > 1 ? path.slice(1).join('.') : path[0];
      groupOf(path.length > 1 ? path[0] : 'controller').append(this.errors.labelled(key, label, input));
    };
    walk(spec, []);
    clear(this.specBox, [...groups.values()]);
  }

  /** The spec as the editor says; `bad` collects what is not valid JSON (then `fallback`). */
  read(bad: Map<string, string>, fallback: Json): Json {
    if (!this.modeJson.checked) return readLeaves(this.leaves, bad);
    try {
      return JSON.parse(this.jsonArea.value) as Json;
    } catch (err) {
      bad.set('controller', `not valid JSON: ${(err as Error).message}`);
      return fallback;
    }
  }

  private setMode(json: boolean): void {
    if (json) this.jsonArea.value = JSON.stringify(readLeaves(this.leaves, new Map()), null, 2);
    else {
      try {
        this.buildFields(JSON.parse(this.jsonArea.value) as Json);
      } catch {
        this.modeJson.checked = true;
        return;
      }
    }
    this.specBox.hidden = json;
    this.jsonWrap.hidden = !json;
    this.onChange();
  }
}

/** The top-level number inputs by key. */
function numberInputs(errors: FieldErrors): { inputs: Map<string, HTMLInputElement>; wraps: HTMLElement[] } {
  const inputs = new Map<string, HTMLInputElement>();
  const wraps = NUMBERS.map((n) => {
    const input = h('input', { type: 'number', inputmode: 'numeric', step: 1, placeholder: n.placeholder });
    inputs.set(n.key, input);
    return errors.labelled(n.key, n.label, input);
  });
  return { inputs, wraps };
}

/** The button that fills in the paper's protocol. */
function protocolButton(inputs: Map<string, HTMLInputElement>): HTMLButtonElement {
  const btn = h('button', {
    class: 'btn small', type: 'button', 'data-action': 'paper-protocol',
    title: 'Fill in the paper’s protocol (§5.3)',
  }, `Paper protocol: ${PAPER_PROTOCOL.trials} × ${PAPER_PROTOCOL.steps.toLocaleString('en-US')} steps, period ${PAPER_PROTOCOL.period.toLocaleString('en-US')}`);
  btn.addEventListener('click', () => {
    for (const k of ['trials', 'steps', 'period'] as const) {
      const input = inputs.get(k);
      if (input) input.value = String(PAPER_PROTOCOL[k]);
    }
  });
  return btn;
}

/** The POST body: the preset's name if the spec is unchanged, else the spec itself; empty
 * numbers are left to the server's defaults. */
function requestBody(
  spec: Json, presetSpec: Json, preset: string, name: string,
  numbers: Map<string, HTMLInputElement>, world: string,
): Record<string, unknown> {
  const body: Record<string, unknown> = {};
  if (deepEqual(spec, presetSpec)) body.preset = preset;
  else body.controller = spec;
  if (name.trim()) body.name = name.trim();
  for (const [key, input] of numbers) {
    const raw = input.value.trim();
    // A number input reports '' for unparsable text too: `validity.badInput` tells them apart.
    if (raw === '' && !input.validity.badInput) continue;
    body[key] = raw === '' ? 'not a number' : Number(raw);
  }
  if (world) body.world = world;
  return body;
}

/** A refused submission's messages: the 422 problems by field, an auth hint, or the error. */
function failureMessages(err: unknown, keys: Iterable<string>): { byField: Map<string, string[]>; general: string[] } {
  if (err instanceof ApiError && err.status === 422) {
    const { byField, general } = mapProblems(err.problems, keys);
    return { byField, general: general.length || byField.size ? general : [err.message] };
  }
  if (err instanceof ApiError && reportAuthRefusal(err)) {
    return { byField: new Map(), general: [`${err.message} — writes need a token: run \`alec token create --role submit\` and paste it in the Token field at the top.`] };
  }
  return { byField: new Map(), general: [err instanceof Error ? err.message : String(err)] };
}

export function submitForm(presets: Preset[], opts: SubmitFormOptions): HTMLFormElement {
  const errors = new FieldErrors();
  const done = h('div', { class: 'form-done', 'aria-live': 'polite' });

  const presetSelect = h('select', null,
    presets.map((p) => h('option', { value: p.name }, `${p.name} — ${p.paper_ref}`)));
  const initial = presets.find((p) => p.name === opts.initialPreset) ?? presets.find((p) => p.name === 'ebii') ?? presets[0];
  if (initial) presetSelect.value = initial.name;
  const presetDesc = h('div', { class: 'field-help' });
  const nameInput = h('input', { type: 'text', autocomplete: 'off', maxlength: 200 });
  const numbers = numberInputs(errors);
  const worldSelect = h('select', null, h('option', { value: '' }, 'default (server)'),
    LAB.worlds.map((w) => h('option', { value: w }, w)));

  let presetSpec: Json = null;
  const refreshModified = () => {
    const spec = editor.read(new Map(), presetSpec);
    editor.modified.textContent = deepEqual(spec, presetSpec) ? `(preset ${presetSelect.value}, unchanged)` : '(modified: submitted as a custom controller)';
  };
  const editor = new SpecEditor(errors, refreshModified);

  const onPreset = () => {
    const p = presets.find((x) => x.name === presetSelect.value);
    if (!p) return;
    presetSpec = p.spec as unknown as Json;
    clear(presetDesc, h('span', { class: 'swatch', style: `background:${controllerColor(p.name)}` }), ` ${p.description}`);
    editor.load(presetSpec);
    nameInput.placeholder = p.name;
    refreshModified();
  };
  presetSelect.addEventListener('change', onPreset);

  const showErrors = (byField: Map<string, string[]>, general: string[]) =>
    errors.show(byField, general, (key) => {
      if (key.startsWith('controller')) editor.details.open = true;
    });

  const submit = h('button', { class: 'btn primary', type: 'submit' }, 'Queue experiment');
  const form = h('form', { class: 'submit-form', novalidate: true, 'aria-label': 'New experiment' },
    errors.general,
    errors.labelled('preset', 'Controller preset', presetSelect, presetDesc),
    errors.labelled('name', 'Name', nameInput),
    h('div', { class: 'protocol-row' }, protocolButton(numbers.inputs)),
    h('div', { class: 'field-row' }, numbers.wraps),
    errors.labelled('world', 'World', worldSelect),
    editor.details,
    h('div', { class: 'form-actions' }, submit, done));

  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    errors.clear();
    done.textContent = '';
    const local = new Map<string, string>();
    const spec = editor.read(local, presetSpec);
    if (local.size) {
      showErrors(new Map([...local].map(([k, v]) => [k, [v]])), []);
      return;
    }
    const body = requestBody(spec, presetSpec, presetSelect.value, nameInput.value, numbers.inputs, worldSelect.value);
    submit.disabled = true;
    try {
      const exp = await api.createExperiment(body as ExperimentCreate, { token: getToken() });
      done.replaceChildren(h('span', { class: 'ok' }, 'Queued '), h('a', { href: `#/experiments/${exp.id}` }, `#${exp.id} ${exp.name}`));
      opts.onCreated(exp);
    } catch (err) {
      const { byField, general } = failureMessages(err, errors.fields.keys());
      showErrors(byField, general);
    } finally {
      submit.disabled = false;
    }
  });

  onPreset();
  return form;
}
