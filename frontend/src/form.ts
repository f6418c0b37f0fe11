// The submit form, built from GET /api/presets and the field metadata of the OpenAPI document
// (src/generated/fields.json). The server is the validator: the form sends what was typed and
// shows each 422 problem next to the input its `loc` names.
import { api, ApiError, type Experiment, type ExperimentCreate, type Preset } from './api';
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

export function submitForm(presets: Preset[], opts: SubmitFormOptions): HTMLFormElement {
  const fields = new Map<string, Field>();
  const general = h('div', { class: 'form-general', role: 'alert', 'aria-live': 'polite' });
  const done = h('div', { class: 'form-done', 'aria-live': 'polite' });

  const register = (key: string, wrap: HTMLElement, input?: HTMLElement): Field => {
    const error = h('div', { class: 'field-error', 'data-error-for': key, id: `err-${key.replace(/\W/g, '-')}` });
    wrap.append(error);
    wrap.dataset.field = key;
    if (input) input.setAttribute('aria-describedby', error.id);
    const f = { key, wrap, input, error };
    fields.set(key, f);
    return f;
  };

  const labelled = (key: string, label: string, input: HTMLElement, extra?: HTMLElement | null) => {
    const id = `f-${key.replace(/\W/g, '-')}`;
    input.id = id;
    input.setAttribute('name', key);
    const help = fieldHelp(key);
    const wrap = h('div', { class: 'field' }, h('label', { for: id }, label), input, extra ?? null, help);
    register(key, wrap, input);
    if (help) input.setAttribute('aria-describedby', `${help.id} ${input.getAttribute('aria-describedby') ?? ''}`.trim());
    return wrap;
  };

  // -- preset --------------------------------------------------------------------------------
  const presetSelect = h('select', null,
    presets.map((p) => h('option', { value: p.name }, `${p.name} — ${p.paper_ref}`)));
  const initial = presets.find((p) => p.name === opts.initialPreset) ?? presets.find((p) => p.name === 'ebii') ?? presets[0];
  if (initial) presetSelect.value = initial.name;
  const presetDesc = h('div', { class: 'field-help' });

  // -- name, numbers, world ------------------------------------------------------------------
  const nameInput = h('input', { type: 'text', autocomplete: 'off', maxlength: 200 });
  const numberInputs = new Map<string, HTMLInputElement>();
  const numbers = NUMBERS.map((n) => {
    const input = h('input', { type: 'number', inputmode: 'numeric', step: 1, placeholder: n.placeholder });
    numberInputs.set(n.key, input);
    return labelled(n.key, n.label, input);
  });
  const protocolBtn = h('button', {
    class: 'btn small', type: 'button', 'data-action': 'paper-protocol',
    title: 'Fill in the paper’s protocol (§5.3)',
  }, `Paper protocol: ${PAPER_PROTOCOL.trials} × ${PAPER_PROTOCOL.steps.toLocaleString('en-US')} steps, period ${PAPER_PROTOCOL.period.toLocaleString('en-US')}`);
  protocolBtn.addEventListener('click', () => {
    for (const k of ['trials', 'steps', 'period'] as const) {
      const input = numberInputs.get(k);
      if (input) input.value = String(PAPER_PROTOCOL[k]);
    }
  });
  const worldSelect = h('select', null, h('option', { value: '' }, 'default (server)'),
    LAB.worlds.map((w) => h('option', { value: w }, w)));

  // -- controller spec ------------------------------------------------------------------------
  const specBox = h('div', { class: 'spec-fields' });
  const jsonArea = h('textarea', { rows: 14, spellcheck: 'false', class: 'mono' });
  const modeFields = h('input', { type: 'radio', name: 'spec-mode', value: 'fields', checked: true });
  const modeJson = h('input', { type: 'radio', name: 'spec-mode', value: 'json' });
  const modified = h('span', { class: 'muted small' });
  const details = h('details', { class: 'spec' },
    h('summary', null, 'Controller spec ', modified),
    h('div', { class: 'spec-mode' },
      h('label', null, modeFields, ' fields'), h('label', null, modeJson, ' JSON')),
    specBox);
  const jsonWrap = h('div', { class: 'field', hidden: true }, jsonArea);
  details.append(jsonWrap);
  register('controller', details, jsonArea);

  let leafKeys: { key: string; value: Json; input: HTMLInputElement | HTMLSelectElement }[] = [];
  let presetSpec: Json = null;

  const buildSpecFields = (spec: Json) => {
    for (const k of [...fields.keys()]) if (k.startsWith('controller.')) fields.delete(k);
    leafKeys = [];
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
      const meta = FIELDS[key];
      let input: HTMLInputElement | HTMLSelectElement;
      if (meta?.enum && typeof v === 'string') {
        input = h('select', null, meta.enum.map((o) => h('option', { value: o }, o)));
        input.value = v;
      } else if (typeof v === 'boolean') {
        input = h('input', { type: 'checkbox', checked: v });
      } else if (typeof v === 'number') {
        input = h('input', { type: 'number', step: 'any', value: v, min: meta?.minimum ?? null, max: meta?.maximum ?? null });
      } else {
        input = h('input', { type: 'text', value: v === null || typeof v === 'string' ? (v ?? '') : JSON.stringify(v), 'data-json': typeof v !== 'string' ? 'true' : null });
        if (v === null) input.placeholder = 'null';
      }
      input.addEventListener('input', refreshModified);
      input.addEventListener('change', refreshModified);
      leafKeys.push({ key, value: v, input });
      const label = path.length > 1 ? path.slice(1).join('.') : path[0];
      groupOf(path.length > 1 ? path[0] : 'controller').append(labelled(key, label, input));
    };
    walk(spec, []);
    clear(specBox, [...groups.values()]);
  };

  /** The spec as the inputs say; `bad` collects inputs that are not valid JSON. */
  const readFields = (bad: Map<string, string>): Json => {
    const out: Record<string, Json> = {};
    for (const { key, value, input } of leafKeys) {
      let v: Json;
      if (input instanceof HTMLInputElement && input.type === 'checkbox') v = input.checked;
      else if (input instanceof HTMLInputElement && input.type === 'number') {
        v = input.value === '' ? null : Number(input.value);
        if (typeof v === 'number' && !Number.isFinite(v)) v = input.value;
      } else if (input.dataset.json) {
        const text = input.value.trim();
        try {
          v = text === '' ? null : (JSON.parse(text) as Json);
        } catch {
          bad.set(key, 'not valid JSON (lists look like ["energy", "welfare"])');
          v = value;
        }
      } else v = input.value;
      const path = key.split('.').slice(1);
      let o = out;
      for (const p of path.slice(0, -1)) o = (o[p] ??= {}) as Record<string, Json>;
      o[path[path.length - 1]] = v;
    }
    return out;
  };

  const readSpec = (bad: Map<string, string>): Json => {
    if (!modeJson.checked) return readFields(bad);
    try {
      return JSON.parse(jsonArea.value) as Json;
    } catch (err) {
      bad.set('controller', `not valid JSON: ${(err as Error).message}`);
      return presetSpec;
    }
  };

  function refreshModified() {
    const spec = readSpec(new Map());
    modified.textContent = deepEqual(spec, presetSpec) ? `(preset ${presetSelect.value}, unchanged)` : '(modified: submitted as a custom controller)';
  }

  const setMode = (json: boolean) => {
    if (json) jsonArea.value = JSON.stringify(readFields(new Map()), null, 2);
    else {
      try {
        buildSpecFields(JSON.parse(jsonArea.value) as Json);
      } catch {
        modeJson.checked = true;
        return;
      }
    }
    specBox.hidden = json;
    jsonWrap.hidden = !json;
    refreshModified();
  };
  modeFields.addEventListener('change', () => setMode(false));
  modeJson.addEventListener('change', () => setMode(true));
  jsonArea.addEventListener('input', refreshModified);

  const onPreset = () => {
    const p = presets.find((x) => x.name === presetSelect.value);
    if (!p) return;
    presetSpec = p.spec as unknown as Json;
    clear(presetDesc, h('span', { class: 'swatch', style: `background:${controllerColor(p.name)}` }), ` ${p.description}`);
    buildSpecFields(presetSpec);
    jsonArea.value = JSON.stringify(presetSpec, null, 2);
    nameInput.placeholder = p.name;
    refreshModified();
  };
  presetSelect.addEventListener('change', onPreset);

  // -- errors ---------------------------------------------------------------------------------
  const clearErrors = () => {
    for (const f of fields.values()) {
      f.error.textContent = '';
      f.wrap.classList.remove('invalid');
      f.input?.removeAttribute('aria-invalid');
    }
    general.replaceChildren();
  };
  const showErrors = (byField: Map<string, string[]>, generalMsgs: string[]) => {
    let first: Field | null = null;
    for (const [key, msgs] of byField) {
      const f = fields.get(key);
      if (!f) continue;
      f.error.textContent = msgs.join('; ');
      f.wrap.classList.add('invalid');
      f.input?.setAttribute('aria-invalid', 'true');
      if (key.startsWith('controller')) details.open = true;
      first ??= f;
    }
    if (generalMsgs.length) general.append(h('div', { class: 'alert error' }, generalMsgs.join('; ')));
    (first?.input ?? null)?.focus({ preventScroll: true });
    (first?.wrap ?? general).scrollIntoView({ block: 'nearest' });
  };

  // -- submit ---------------------------------------------------------------------------------
  const submit = h('button', { class: 'btn primary', type: 'submit' }, 'Queue experiment');
  const form = h('form', { class: 'submit-form', novalidate: true, 'aria-label': 'New experiment' },
    general,
    labelled('preset', 'Controller preset', presetSelect, presetDesc),
    labelled('name', 'Name', nameInput),
    h('div', { class: 'protocol-row' }, protocolBtn),
    h('div', { class: 'field-row' }, numbers),
    labelled('world', 'World', worldSelect),
    details,
    h('div', { class: 'form-actions' }, submit, done));

  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    clearErrors();
    done.textContent = '';
    const local = new Map<string, string>();
    const spec = readSpec(local);
    if (local.size) {
      showErrors(new Map([...local].map(([k, v]) => [k, [v]])), []);
      return;
    }
    const body: Record<string, unknown> = {};
    if (deepEqual(spec, presetSpec)) body.preset = presetSelect.value;
    else body.controller = spec;
    if (nameInput.value.trim()) body.name = nameInput.value.trim();
    for (const [key, input] of numberInputs) {
      const raw = input.value.trim();
      // A number input reports '' for unparsable text too: `validity.badInput` tells them apart.
      if (raw === '' && !input.validity.badInput) continue;
      body[key] = raw === '' ? 'not a number' : Number(raw);
    }
    if (worldSelect.value) body.world = worldSelect.value;
    submit.disabled = true;
    try {
      const exp = await api.createExperiment(body as ExperimentCreate, { token: getToken() });
      done.replaceChildren(h('span', { class: 'ok' }, 'Queued '), h('a', { href: `#/experiments/${exp.id}` }, `#${exp.id} ${exp.name}`));
      opts.onCreated(exp);
    } catch (err) {
      if (err instanceof ApiError && err.status === 422) {
        const { byField, general: g } = mapProblems(err.problems, fields.keys());
        showErrors(byField, g.length || byField.size ? g : [err.message]);
      } else if (err instanceof ApiError && (err.status === 401 || err.status === 403)) {
        document.dispatchEvent(new CustomEvent('alec:auth-error'));
        showErrors(new Map(), [`${err.message} — writes need a token: run \`alec token create --role submit\` and paste it in the Token field at the top.`]);
      } else {
        showErrors(new Map(), [err instanceof Error ? err.message : String(err)]);
      }
    } finally {
      submit.disabled = false;
    }
  });

  onPreset();
  return form;
}
